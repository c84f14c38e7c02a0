# Writes rough_metals.gltf/.bin (docs/RENDERING.md "Rough metals"): a ground, a square light and four
# copper boxes of roughness 0, 0.3, 0.6, 0.9. Run: python3 make_rough_metals.py in a scratch folder.
import json, struct, math
pos=[]; idx=[]; meshes=[]; views=[]; acc=[]; buf=bytearray()
def add_mesh(P, I, mat):
    global buf
    po=len(buf); buf+=struct.pack('<%df'%len(P),*P)
    io=len(buf); buf+=struct.pack('<%dI'%len(I),*I)
    views.append({"buffer":0,"byteOffset":po,"byteLength":4*len(P)})
    views.append({"buffer":0,"byteOffset":io,"byteLength":4*len(I)})
    xs=P[0::3]; ys=P[1::3]; zs=P[2::3]
    acc.append({"bufferView":len(views)-2,"componentType":5126,"count":len(P)//3,"type":"VEC3","min":[min(xs),min(ys),min(zs)],"max":[max(xs),max(ys),max(zs)]})
    acc.append({"bufferView":len(views)-1,"componentType":5125,"count":len(I),"type":"SCALAR"})
    meshes.append({"primitives":[{"attributes":{"POSITION":len(acc)-2},"indices":len(acc)-1,"material":mat}]})
    return len(meshes)-1
def quad(c,a,b):
    P=[]; 
    for q in [c,[c[i]+a[i] for i in range(3)],[c[i]+a[i]+b[i] for i in range(3)],[c[i]+b[i] for i in range(3)]]: P+=q
    return P,[0,1,2,0,2,3]
def box(lo,hi):
    P=[];I=[]
    faces=[([lo[0],lo[1],hi[2]],[hi[0]-lo[0],0,0],[0,hi[1]-lo[1],0]),([hi[0],lo[1],lo[2]],[lo[0]-hi[0],0,0],[0,hi[1]-lo[1],0]),
           ([hi[0],lo[1],hi[2]],[0,0,lo[2]-hi[2]],[0,hi[1]-lo[1],0]),([lo[0],lo[1],lo[2]],[0,0,hi[2]-lo[2]],[0,hi[1]-lo[1],0]),
           ([lo[0],hi[1],hi[2]],[hi[0]-lo[0],0,0],[0,0,lo[2]-hi[2]]),([lo[0],lo[1],lo[2]],[hi[0]-lo[0],0,0],[0,0,hi[2]-lo[2]])]
    for c,a,b in faces:
        q,i=quad(c,a,b); base=len(P)//3; P+=q; I+=[base+k for k in i]
    return P,I
mats=[{"pbrMetallicRoughness":{"baseColorFactor":[0.6,0.6,0.6,1],"metallicFactor":0,"roughnessFactor":1}},
      {"pbrMetallicRoughness":{"baseColorFactor":[0,0,0,1],"metallicFactor":0},"emissiveFactor":[1,1,1],"extensions":{"KHR_materials_emissive_strength":{"emissiveStrength":8}}}]
for r in (0.0,0.3,0.6,0.9):
    mats.append({"pbrMetallicRoughness":{"baseColorFactor":[0.95,0.64,0.54,1],"metallicFactor":1,"roughnessFactor":r}})
nodes=[]
P,I=quad([-4,0,-4],[0,0,8],[8,0,0]); nodes.append({"mesh":add_mesh(P,I,0)})
P,I=quad([-1,3,-1],[2,0,0],[0,0,2]); nodes.append({"mesh":add_mesh(P,I,1)})
for k in range(4):
    x=-1.8+1.2*k
    P,I=box([x-0.45,0,-0.45],[x+0.45,0.9,0.45]); nodes.append({"mesh":add_mesh(P,I,2+k),"rotation":[0,math.sin(0.35),0,math.cos(0.35)]})
# camera looking at origin from (0,2.2,5.5)
eye=[0,2.2,5.5]; ang=math.atan2(2.2-0.4,5.5); q=[-math.sin(ang/2),0,0,math.cos(ang/2)]
nodes.append({"camera":0,"translation":eye,"rotation":q})
g={"asset":{"version":"2.0"},"extensionsUsed":["KHR_materials_emissive_strength"],"materials":mats,"meshes":meshes,
   "accessors":acc,"bufferViews":views,"buffers":[{"uri":"rough_metals.bin","byteLength":len(buf)}],
   "cameras":[{"type":"perspective","perspective":{"yfov":0.75,"znear":0.01}}],"nodes":nodes,"scenes":[{"nodes":list(range(len(nodes)))}],"scene":0}
open('rough_metals.gltf','w').write(json.dumps(g)); open('rough_metals.bin','wb').write(buf)
