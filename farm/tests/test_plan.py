import pytest

from penumbra_farm import plan


def test_split_covers_every_sample_once():
    for spp, chunks in [(1, 1), (10, 3), (4096, 64), (5, 8), (97, 10)]:
        r = plan.split_samples(spp, chunks)
        assert r[0][0] == 0 and r[-1][1] == spp
        assert all(a < b for a, b in r)
        assert all(r[i][1] == r[i + 1][0] for i in range(len(r) - 1))
        assert len(r) == min(spp, chunks)
        sizes = [b - a for a, b in r]
        assert max(sizes) - min(sizes) <= 1
    with pytest.raises(ValueError):
        plan.split_samples(0, 4)
    with pytest.raises(ValueError):
        plan.split_samples(8, 0)


def test_frame_shutters_and_names():
    assert plan.frame_shutters(3, 0.5) == [(0.0, 0.5), (0.5, 1.0), (1.0, 1.5)]
    assert plan.frame_shutters(2, 0.25, start=1.0, interval=1.0) == [(1.0, 1.25), (2.0, 2.25)]
    with pytest.raises(ValueError):
        plan.frame_shutters(2, 0.0)
    assert plan.frame_path("out/a.png", 3, 5) == "out/a_0003.png"
    assert plan.frame_path("a.png", 0, 1) == "a.png"
    assert plan.frame_path("f{frame:03d}.exr", 7, 9) == "f007.exr"
    assert plan.frame_path(None, 1, 2) is None
    assert plan.parse_shutter("0.25..0.5") == (0.25, 0.5)
    with pytest.raises(ValueError):
        plan.parse_shutter("1..0")


def test_chunk_keys():
    assert plan.normalise_chunk_key("3") == "0:3"
    assert plan.normalise_chunk_key("2:05") == "2:5"
    with pytest.raises(ValueError):
        plan.normalise_chunk_key("x")


def test_faults_fire_once(tmp_path):
    f = plan.Faults(str(tmp_path), fail_once=["0:1"], corrupt_once=["0:2"]).to_dict()
    assert plan.take_fault(f, "0:1") == "fail_once"
    assert plan.take_fault(f, "0:1") is None
    assert plan.take_fault(f, "0:2") == "corrupt_once"
    assert plan.take_fault(f, "0:2") is None
    assert plan.take_fault(f, "0:3") is None
    assert plan.take_fault(None, "0:1") is None
    assert plan.corrupt_bytes(b"abcdef") != b"abcdef"


def test_scene_bundle_ships_meshes_and_refuses_outside_files(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "m.obj").write_text("v 0 0 0\n")
    scene = tmp_path / "s.toml"
    scene.write_text('[camera]\nposition=[0,0,1]\nlook_at=[0,0,0]\n[[objects]]\ntype="mesh"\nfile="meshes/m.obj"\nmaterial="x"\n')
    b = plan.scene_bundle(scene)
    assert set(b["files"]) == {"s.toml", "meshes/m.obj"}
    out = plan.materialize_scene(b, tmp_path / "cache")
    assert out.name == "s.toml" and (out.parent / "meshes" / "m.obj").read_text() == "v 0 0 0\n"
    assert plan.materialize_scene(b, tmp_path / "cache") == out
    scene.write_text(scene.read_text().replace("meshes/m.obj", "../m.obj"))
    with pytest.raises(ValueError, match="outside"):
        plan.scene_bundle(scene)
