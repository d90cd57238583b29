import json, sys, math, numpy as np
from collections import defaultdict
def load(p):
    f=open(p); h=json.loads(f.readline()); names=h['features']['names']
    E=[json.loads(l) for l in f]
    return h,names,E
h,names,E=load(sys.argv[1])
_,_,N=load(sys.argv[2])   # noisy twin, same indices, for sigma
ix={n:i for i,n in enumerate(names)}
BR=13/2*(1-0.0088/0.046*math.cos(0.6981317007977318))
def comps(e,prefix,p):
    f=[x if x is not None else float('nan') for x in e['features']]; sp=e['speed_rad_s']; bp=BR*sp/(2*math.pi)
    out=[]
    for k in range(1,9):
        sc=(2*math.pi*k*bp)**(-p)
        if k==1: out.append(complex(f[ix[f'{prefix}_k1_amp']]*sc,0))
        else: out.append(complex(f[ix[f'{prefix}_k{k}_re']],f[ix[f'{prefix}_k{k}_im']])*sc)
    return np.array(out)
def sig(e,prefix,p):
    f=[x if x is not None else float('nan') for x in e['features']]; sp=e['speed_rad_s']; bp=BR*sp/(2*math.pi)
    s=f[ix[f'{prefix}_noise']]
    return np.array([s*(2*math.pi*k*bp)**(-p) for k in range(1,9)])
key=lambda e:(e['shape'],e['depth_mm'],e['length_mm'],e['speed_rad_s'],e['excitation_hz'])
D={key(e):(e,n) for e,n in zip(E,N)}
mode=sys.argv[3] if len(sys.argv)>3 else 'speed'
for prefix,p in [('ord_bpfo',2),('ses_bpfo',0)]:
  res=defaultdict(list)   # (shape) -> list of per-order chi2 contribution arrays
  resp=defaultdict(list)
  for (sh,d,L,s,x),(e,n) in D.items():
    if sh=='none': continue
    if mode=='speed':
        if s not in (13.0,15.0,17.0,19.0) or x not in (100.0,120.0,140.0): continue
        a=D.get((sh,d,L,s-1,x)); b=D.get((sh,d,L,s+1,x))
    else:
        if x not in (110.0,130.0) or s not in (12.,14.,16.,18.,20.): continue
        a=D.get((sh,d,L,s,x-10)); b=D.get((sh,d,L,s,x+10))
    ya,yb,yt=comps(a[0],prefix,p),comps(b[0],prefix,p),comps(e,prefix,p)
    sg=sig(n,prefix,p)
    lin=(ya+yb)/2
    # polar: magnitude linear, phase linear (shortest arc)
    ma,mb=abs(ya),abs(yb); pa,pb=np.angle(ya),np.angle(yb)
    dp=(pb-pa+np.pi)%(2*np.pi)-np.pi
    pol=(ma+mb)/2*np.exp(1j*(pa+dp/2))
    for nm,pred in [('lin',lin),('polar',pol)]:
        err=yt-pred
        c=np.concatenate([[ (err[0].real/sg[0])**2 ], (err[1:].real/sg[1:])**2+(err[1:].imag/sg[1:])**2])
        res[(nm,sh,d)].append(c)
    resp[(sh,d)].append(np.concatenate([[ (yt[0].real/sg[0])**2], abs(yt[1:])**2/sg[1:]**2]))
  print('==',prefix,mode,' mean chi2 contribution of interpolation error per order (k=1..8), in units of 20 dB noise var; [signal SNR per order]')
  for k in sorted(res):
      a=np.array(res[k]); print(k, 'tot %.1f'%np.nansum(a,1).mean(), 'med %.1f'%np.median(np.nansum(a,1)), np.round(np.nanmean(a,0),1))
  for k in sorted(resp):
      a=np.array(resp[k]); print('signal',k, np.round(np.nanmean(a,0),0))
