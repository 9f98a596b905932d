"""penumbra-farm: render Penumbra scenes on a Ray cluster.

A render of samples [0, spp) is split into chunks of sample indices [a, b); each chunk is a Ray
task that runs ``penumbra render SCENE --samples a..b --partial part.exr`` on a worker and
returns the partial's bytes. The driver verifies every partial (``penumbra verify``: checksum,
header, sample range), recomputes lost, failed or corrupt chunks, merges the partials as they
arrive (``penumbra merge --partial``) and writes the finished image, which is bit-identical to
a single ``penumbra render`` of [0, spp).
"""

__version__ = "0.1.0"
