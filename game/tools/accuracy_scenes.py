# Writes the accuracy scenes of docs/accuracy.md as glTF binaries, with numpy alone
# (none of the engine's code): a UV-sphere glass ball (64 x 32 facets, KHR_materials_
# transmission and _ior) 1.2 m over a floor of albedo 0.8; the same ball 1.3 m up, its
# paraxial focus 0.1 m over the floor; an open mirror ring (128 facets) standing on the
# floor; the same ring tilted 35 degrees in its own vertices (its axis is not the mesh's
# +Y), 0.8 m up; a glass cube (0.8 m, turned 30 degrees) 0.9 m over the floor. No bake sidecars: the engine's defaults apply.
#
# Usage: python3 game/tools/accuracy_scenes.py OUT_DIR
import json, os, struct, sys
import numpy as np

def uv_sphere(r, seg, rings):
    P=[];N=[];T=[]
    for i in range(rings+1):
        th=np.pi*i/rings
        for j in range(seg+1):
            ph=2*np.pi*j/seg
            n=[np.sin(th)*np.cos(ph), np.cos(th), np.sin(th)*np.sin(ph)]
            P.append([r*c for c in n]); N.append(n)
    for i in range(rings):
        for j in range(seg):
            a=i*(seg+1)+j; b=a+seg+1
            if i>0: T.append([a,a+1,b])
            if i<rings-1: T.append([a+1,b+1,b])
    return np.array(P,'f4'),np.array(N,'f4'),np.array(T,'u4')

def ring(r, h, seg):
    P=[];N=[];T=[]
    for j in range(seg+1):
        ph=2*np.pi*j/seg; n=[np.cos(ph),0,np.sin(ph)]
        P+= [[r*n[0],0,r*n[2]],[r*n[0],h,r*n[2]]]; N+=[n,n]
    for j in range(seg):
        a=2*j; T+=[[a,a+1,a+3],[a,a+3,a+2]]
    return np.array(P,'f4'),np.array(N,'f4'),np.array(T,'u4')

def cube(h, yaw):
    c, s_ = np.cos(yaw), np.sin(yaw)
    rot = lambda v: [c*v[0]+s_*v[2], v[1], -s_*v[0]+c*v[2]]
    P=[];N=[];T=[]
    for axis in range(3):
        for sign in (-1, 1):
            n=[0,0,0]; n[axis]=sign
            u=[0,0,0]; u[(axis+1)%3]=1
            v=[0,0,0]; v[(axis+2)%3]=1
            base=len(P)
            for a,b in [(-1,-1),(1,-1),(1,1),(-1,1)]:
                P.append(rot([h*(n[k]+a*u[k]+b*v[k]) for k in range(3)])); N.append(rot(n))
            T+= [[base,base+1,base+2],[base,base+2,base+3]] if sign>0 else [[base,base+2,base+1],[base,base+3,base+2]]
    return np.array(P,'f4'),np.array(N,'f4'),np.array(T,'u4')

def tilted(mesh, angle):
    P, N, T = mesh
    c, s_ = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]], 'f4')
    return (P @ R.T).astype('f4'), (N @ R.T).astype('f4'), T

def floor(s):
    P=np.array([[-s,0,-s],[s,0,-s],[s,0,s],[-s,0,s]],'f4'); N=np.array([[0,1,0]]*4,'f4')
    return P,N,np.array([[0,2,1],[0,3,2]],'u4')

def look_at(eye, target):
    f=np.array(target,float)-eye; f/=np.linalg.norm(f); z=-f
    x=np.cross([0,1,0],z); x/=np.linalg.norm(x); y=np.cross(z,x)
    m=np.array([x,y,z]).T
    w=np.sqrt(max(0,1+m[0,0]+m[1,1]+m[2,2]))/2
    return [(m[2,1]-m[1,2])/(4*w),(m[0,2]-m[2,0])/(4*w),(m[1,0]-m[0,1])/(4*w),w]

def write(path, objects, eye, target):
    bin=b''; views=[]; acc=[]; meshes=[]; nodes=[]; mats=[]
    def add(arr, target, typ, ctype):
        nonlocal bin
        off=len(bin); data=arr.tobytes(); bin+=data+b'\0'*((4-len(data)%4)%4)
        views.append({"buffer":0,"byteOffset":off,"byteLength":len(data),"target":target})
        a={"bufferView":len(views)-1,"componentType":ctype,"count":int(arr.shape[0]) if typ!="SCALAR" else int(arr.size),"type":typ}
        if typ=="VEC3" and ctype==5126: a["min"]=arr.min(0).tolist(); a["max"]=arr.max(0).tolist()
        acc.append(a); return len(acc)-1
    for name,(P,N,T),mat,pos in objects:
        p=add(P,34962,"VEC3",5126); n=add(N,34962,"VEC3",5126); i=add(T.reshape(-1),34963,"SCALAR",5125)
        mats.append(dict(name=name,**mat))
        meshes.append({"name":name,"primitives":[{"attributes":{"POSITION":p,"NORMAL":n},"indices":i,"material":len(mats)-1}]})
        nodes.append({"name":name,"mesh":len(meshes)-1,"translation":pos})
    nodes.append({"name":"Camera","camera":0,"translation":list(map(float,eye)),"rotation":look_at(np.array(eye,float),target)})
    nodes.append({"name":"Sun","extensions":{"KHR_lights_punctual":{"light":0}}})
    g={"asset":{"version":"2.0","generator":"hand-written numpy"},"scene":0,"scenes":[{"nodes":list(range(len(nodes)))}],
       "nodes":nodes,"meshes":meshes,"materials":mats,"accessors":acc,"bufferViews":views,"buffers":[{"byteLength":len(bin)}],
       "cameras":[{"type":"perspective","perspective":{"yfov":0.7,"znear":0.05}}],
       "extensionsUsed":["KHR_materials_transmission","KHR_materials_ior","KHR_lights_punctual"],
       "extensions":{"KHR_lights_punctual":{"lights":[{"type":"directional","intensity":1.0}]}}}
    j=json.dumps(g).encode(); j+=b' '*((4-len(j)%4)%4)
    out=struct.pack('<III',0x46546C67,2,12+8+len(j)+8+len(bin))+struct.pack('<II',len(j),0x4E4F534A)+j+struct.pack('<II',len(bin),0x004E4942)+bin
    open(path,'wb').write(out)

diffuse={"pbrMetallicRoughness":{"baseColorFactor":[0.8,0.8,0.8,1],"metallicFactor":0,"roughnessFactor":1}}
glass={"pbrMetallicRoughness":{"baseColorFactor":[1,1,1,1],"metallicFactor":0,"roughnessFactor":0},
       "extensions":{"KHR_materials_transmission":{"transmissionFactor":1.0},"KHR_materials_ior":{"ior":1.5}}}
mirror={"pbrMetallicRoughness":{"baseColorFactor":[0.95,0.95,0.95,1],"metallicFactor":1,"roughnessFactor":0}}
out = sys.argv[1] if len(sys.argv) > 1 else '.'
os.makedirs(out, exist_ok=True)
write(os.path.join(out, 'ball.glb'),[("floor",floor(8),diffuse,[0,0,0]),("ball",uv_sphere(0.8,64,32),glass,[0,1.2,0])],[0,3.2,5.5],[0,0.3,0])
write(os.path.join(out, 'ballfocus.glb'),[("floor",floor(8),diffuse,[0,0,0]),("ball",uv_sphere(0.8,64,32),glass,[0,1.3,0])],[0,4.0,4.0],[0,0.3,0])
write(os.path.join(out, 'ring.glb'),[("floor",floor(8),diffuse,[0,0,0]),("ring",ring(1.0,0.6,128),mirror,[0,0,0])],[0,3.5,3.0],[0,0,0])
write(os.path.join(out, 'cube.glb'),[("floor",floor(8),diffuse,[0,0,0]),("cube",cube(0.4,0.52),glass,[0,0.9,0])],[0,3.2,5.0],[0,0.3,0])
write(os.path.join(out, 'ringtilt.glb'),[("floor",floor(8),diffuse,[0,0,0]),("ring",tilted(ring(1.0,0.6,128),0.61),mirror,[0,0.8,0])],[0,3.5,3.5],[0,0.4,0])
