# The rows of `bench/variants.sh VARIANTS_OUT` whose scenes have Mitsuba references in
# HELDOUT_DIR/refs (mitsuba_refs.sh: the held-out scenes, or any others), recomputed against
# them; and Penumbra's own references against Mitsuba's.
#   $PEERS_PYTHON bench/heldout/compare.py VARIANTS_OUT HELDOUT_DIR [PEERS_TOOLS]
import os, sys
out, held = sys.argv[1], sys.argv[2]
tools = sys.argv[3] if len(sys.argv) > 3 else os.path.join(os.path.dirname(os.path.abspath(__file__)), '../../../shared/peers/tools')
sys.path.insert(0, tools); import metrics
cells=lambda l: [x.strip() for x in l.strip().strip('|').split('|')]
rows=[l for l in open(f'{out}/variants.md') if l.startswith('| ') and os.path.exists(f'{held}/refs/{cells(l)[0]}_ref.exr')]
print('| scene | P t@1% | adaptive t@1% | Mitsuba t@1% | ratio P/M | ratio adaptive/M | rel_rmse_c P / A / M | Penumbra ref vs Mitsuba ref: rel_rmse_c, mean ratio |')
print('|---|---|---|---|---|---|---|---|')
for l in rows:
    c=cells(l)
    v=c[0]; t1=[float(c[1]),float(c[2]),float(c[3])]; e=[float(x) for x in c[6].split('/')]
    secs=[t*(0.01/ee)**2 for t,ee in zip(t1,e)]
    mr=metrics.read_exr(f'{held}/refs/{v}_ref.exr'); mv=metrics.read_exr(f'{held}/refs/{v}_ref_var.exr')
    E={}
    for k in ('pen','ada','mi'):
        E[k]=metrics.compare(metrics.read_exr(f'{out}/{k}_{v}.exr'),mr,ref_var=mv,with_flip=False)['rel_rmse_c']
    T=[s*(E[k]/0.01)**2 for s,k in zip(secs,('pen','ada','mi'))]
    pr=metrics.read_exr(f'{out}/refs/{v}_ref.exr'); pv=metrics.read_exr(f'{out}/refs/{v}_ref_var.exr')
    b=metrics.compare(pr,mr,ref_var=mv+pv,with_flip=False)
    print(f"| {v} | {T[0]:.3g} | {T[1]:.3g} | {T[2]:.3g} | {T[0]/T[2]:.2f} | {T[1]/T[2]:.2f} | {E['pen']:.4f} / {E['ada']:.4f} / {E['mi']:.4f} | {b['rel_rmse_c']:.4f}, {pr.mean()/mr.mean():.4f} |")
