import json, sys, math, numpy as np
from collections import defaultdict
def load(p):
    f=open(p); h=json.loads(f.readline()); names=h['features']['names']
    return names,[json.loads(l) for l in f]
names,E=load(sys.argv[1]); _,N=load(sys.argv[2]); mode=sys.argv[3]
ix={n:i for i,n in enumerate(names)}
K=np.arange(1,9)
def comps(e,prefix='ses_bpfo'):
    f=[x if x is not None else float('nan') for x in e['features']]
    return np.array([complex(f[ix[f'{prefix}_k1_amp']],0)]+[complex(f[ix[f'{prefix}_k{k}_re']],f[ix[f'{prefix}_k{k}_im']]) for k in range(2,9)])
def rot(y,d): return y*np.exp(1j*K*d)
def fitd(y,ref,w=None):
    ds=np.linspace(-np.pi,np.pi,721); c=[np.sum(np.abs(rot(y,d)-ref)**2) for d in ds]; d0=ds[int(np.argmin(c))]
    ds=np.linspace(d0-0.01,d0+0.01,201); c=[np.sum(np.abs(rot(y,d)-ref)**2) for d in ds]; return ds[int(np.argmin(c))]
key=lambda e:(e['shape'],e['depth_mm'],e['length_mm'],e['speed_rad_s'],e['excitation_hz'])
D={key(e):(e,n) for e,n in zip(E,N)}
out=defaultdict(lambda: defaultdict(list))
for (sh,d,L,s,x),(e,n) in D.items():
    if sh=='none': continue
    if mode=='speed':
        if s not in (13.,15.,17.,19.) or x not in (100.,120.,140.): continue
        A=D[(sh,d,L,s-1,x)]; B=D[(sh,d,L,s+1,x)]
    else:
        if x not in (110.,130.) or s not in (12.,14.,16.,18.,20.): continue
        A=D[(sh,d,L,s,x-10)]; B=D[(sh,d,L,s,x+10)]
    ya,yb,yt=comps(A[0]),comps(B[0]),comps(e)
    sg=n['features'][ix['ses_bpfo_noise']]
    def chi(r): return np.sum(np.abs(r)**2)/sg**2   # k1 imag is 0
    lin=(ya+yb)/2
    out['1 as now'][sh].append(chi(yt-lin))
    dt=fitd(yt,lin); out['2 target delta free'][sh].append(chi(rot(yt,dt)-lin))
    yb2=rot(yb,fitd(yb,ya)); lin2=(ya+yb2)/2; dt=fitd(yt,lin2)
    out['3 library aligned + delta free'][sh].append(chi(rot(yt,dt)-lin2))
    out['4 library aligned, delta of target as now'][sh].append(chi(yt-lin2))
    # signal
    out['0 signal |y|^2/s^2'][sh].append(chi(yt))
for m in sorted(out):
    print(m, '  '.join('%s: mean %.0f med %.0f p90 %.0f'%(sh,np.mean(v),np.median(v),np.percentile(v,90)) for sh,v in sorted(out[m].items())))
