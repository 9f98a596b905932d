# Held-out peers-scene/1 scenes (H1-H8), written after the code to check that the variants'
# ratios are not tuned to their scenes, and their meshes (two quad-faced tori).
#   python3 bench/heldout/make_scenes.py OUT_DIR   (then bench/heldout/mitsuba_refs.sh OUT_DIR)
# The icosphere mesh is copied from bench/variants/meshes. docs/benchmarks.md §2g has the results.
import json, math, os, shutil, sys
OUT = sys.argv[1] if len(sys.argv) > 1 else 'target/heldout'
os.makedirs(f'{OUT}/meshes', exist_ok=True)
shutil.copy(os.path.join(os.path.dirname(os.path.abspath(__file__)), '../variants/meshes/icosphere4.obj'), f'{OUT}/meshes/')
def torus(path, R, r, nu, nv, cx, cy, cz, tilt):
    vs=[]; fs=[]
    ct,st=math.cos(tilt),math.sin(tilt)
    for i in range(nu):
        a=2*math.pi*i/nu
        for j in range(nv):
            b=2*math.pi*j/nv
            x=(R+r*math.cos(b))*math.cos(a); z=(R+r*math.cos(b))*math.sin(a); y=r*math.sin(b)
            y2=y*ct-z*st; z2=y*st+z*ct
            vs.append((x+cx,y2+cy,z2+cz))
    for i in range(nu):
        for j in range(nv):
            a=i*nv+j; b=((i+1)%nu)*nv+j; c=((i+1)%nu)*nv+(j+1)%nv; d=i*nv+(j+1)%nv
            fs.append((a+1,b+1,c+1,d+1))
    with open(path,'w') as f:
        f.write('# torus, quads\n')
        for v in vs: f.write('v %.6f %.6f %.6f\n'%v)
        for q in fs: f.write('f %d %d %d %d\n'%q)
torus(f'{OUT}/meshes/torus.obj',0.7,0.28,48,24,0.3,0.62,0.2,0.9)
torus(f'{OUT}/meshes/torus_glass.obj',0.75,0.3,64,32,0.4,0.62,0.3,1.2)
G=lambda m,s=12:{"type":"quad","corner":[-s,0,s],"edge_u":[2*s,0,0],"edge_v":[0,0,-2*s],"material":m}
D=lambda a:{"type":"diffuse","albedo":a}
def cam(p,l,fov,ap=0.0,fd=None,up=(0,1,0)):
    c={"position":list(p),"look_at":list(l),"up":list(up),"vfov_deg":fov,"aperture_radius":ap}
    if fd: c["focus_distance"]=fd
    return c
def sph(c,r,m): return {"type":"sphere","center":list(c),"radius":r,"material":m}
def light(c,r,L): return {"type":"sphere","center":list(c),"radius":r,"radiance":list(L)}
S={}
S['H1_light_top_edge']=dict(image={"width":320,"height":240},camera=cam((0.5,1.6,6.2),(0.2,1.2,0),42),
 integrator={"type":"direct","max_depth":8},materials={"g":D([0.7,0.68,0.62]),"t":D([0.75,0.3,0.55]),"s":D([0.3,0.7,0.4])},
 objects=[G("g"),{"type":"mesh","file":"meshes/torus.obj","normals":"flat","material":"t"},sph((-1.5,0.45,0.9),0.45,"s")],
 lights=[light((-0.6,3.62,-0.5),0.4,[60,55,50])])
S['H2_black_occluder_edge']=dict(image={"width":320,"height":240},camera=cam((0,1.1,6),(0,1.0,0),38),
 integrator={"type":"direct","max_depth":8},materials={"g":D([0.75,0.75,0.75]),"w":D([0.8,0.8,0.8])},
 objects=[G("g",15),sph((1.2,0.6,0.3),0.6,"w")],
 lights=[light((-0.4,1.3,-1.5),0.3,[150,140,120]),light((0.03,1.25,0.2),0.35,[0,0,0]),light((3,5,4),0.8,[8,8,9])])
S['H3_bokeh_two_lights']=dict(image={"width":320,"height":240},camera=cam((0.4,1.2,5.5),(0,0.5,0),40,0.35,4.0),
 integrator={"type":"direct","max_depth":8},materials={"g":D([0.6,0.6,0.6]),"a":D([0.85,0.6,0.2]),"b":D([0.3,0.5,0.85])},
 objects=[G("g"),sph((0.3,0.45,1.5),0.45,"a"),sph((-1.0,0.5,-1.0),0.5,"b"),sph((1.4,0.35,-2.0),0.35,"a")],
 lights=[light((-1.8,1.8,-8),0.12,[200,180,150]),light((1.2,1.3,-9),0.1,[120,150,220]),light((-3,5,3),0.9,[10,10,10])])
S['H4_mirror_caustic']=dict(image={"width":320,"height":240},camera=cam((-0.8,2.2,6.5),(0.2,0.6,0),40),
 integrator={"type":"path","max_depth":6},materials={"g":D([0.75,0.75,0.75]),"m":{"type":"mirror"},"r":D([0.8,0.3,0.2])},
 objects=[G("g"),sph((0.6,0.7,0.2),0.7,"m"),sph((-1.2,0.45,-0.3),0.45,"r")],
 lights=[light((2.5,3.2,-2.0),0.3,[120,120,115])])
S['H5_tilted_wide_mesh']=dict(image={"width":360,"height":200},camera=cam((1.8,2.2,5.5),(0,0.8,0),34,up=(0.25,1,0)),
 integrator={"type":"direct","max_depth":8},materials={"g":D([0.65,0.65,0.65]),"b":D([0.5,0.55,0.8])},
 objects=[G("g"),{"type":"mesh","file":"meshes/icosphere4.obj","normals":"flat","material":"b"}],
 lights=[light((-1.9,1.9,0.2),0.25,[80,75,70]),light((3,4.5,-3),1.2,[5,5,5])])
S['H6_glass_torus']=dict(image={"width":320,"height":240},camera=cam((-1.0,2.4,6.5),(0.3,0.5,0.4),42),
 integrator={"type":"path","max_depth":8},materials={"g":D([0.75,0.75,0.75]),"gl":{"type":"dielectric","ior":1.45},"o":D([0.8,0.35,0.15])},
 objects=[G("g"),{"type":"mesh","file":"meshes/torus_glass.obj","normals":"flat","material":"gl"},sph((-1.6,0.5,-0.4),0.5,"o")],
 lights=[light((-1.75,3.8,-3.0),0.4,[100,100,100])])
S['H7_glass_light_in_frame_depth3']=dict(image={"width":320,"height":240},camera=cam((0,1.5,6),(0,0.8,0),45),
 integrator={"type":"path","max_depth":3},materials={"g":D([0.7,0.7,0.7]),"gl":{"type":"dielectric","ior":1.5},"w":D([0.8,0.8,0.8])},
 objects=[G("g"),sph((-0.5,0.6,0.5),0.6,"gl"),sph((1.0,0.5,-0.5),0.5,"w")],
 lights=[light((1.9,2.2,-1.0),0.3,[50,50,50])])
S['H8_huge_close_light']=dict(image={"width":320,"height":240},camera=cam((0,1.4,6.5),(0,0.8,0),40),
 integrator={"type":"direct","max_depth":8},materials={"g":D([0.7,0.7,0.7]),"a":D([0.8,0.2,0.2]),"b":D([0.2,0.7,0.3])},
 objects=[G("g"),sph((-0.7,0.5,0),0.5,"a"),sph((0.8,0.4,0.8),0.4,"b")],
 lights=[light((3.6,3.0,-1.5),2.2,[2.5,2.4,2.2])])
for k,v in S.items():
    d={"format":"peers-scene/1","name":k,"description":"held-out check scene"}; d.update(v)
    json.dump(d,open(f'{OUT}/{k}.json','w'),indent=1)
