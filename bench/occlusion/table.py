import collections, statistics, sys
rows=[l.rstrip('\n').split('\t') for l in open(sys.argv[1])]
g=collections.OrderedDict()
for r in rows: g.setdefault(tuple(r[:5]),[]).append(r)
dev={'cold':'--cold','throttle':'100 MB/s','budget':'100 MB/s, 2 MiB'}
vol={'cthead':'CThead','lidc2':'LIDC2'}
print("| volume | view | TF | device | MiB read on / off | bricks read on / off | occluded | total s on | total s off | reach s | images |")
print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---|")
keys=sorted(set(k[:4] for k in g), key=lambda k:[list(g).index(x) for x in g if x[:4]==k][0])
def med(v): return statistics.median(v)
for k in keys:
    on=g[k+('on',)]; off=g[k+('off',)]
    def mib(rs): 
        v=[int(r[7])/2**20 for r in rs]; m=med(v)
        return f"{m:.1f}" if min(v)==max(v) else f"{m:.1f} ({min(v):.1f}–{max(v):.1f})"
    def br(rs):
        v=[int(r[8]) for r in rs]; m=int(med(v))
        return f"{m}" if min(v)==max(v) else f"{m} ({min(v)}–{max(v)})"
    def t(rs):
        v=[float(r[6]) for r in rs]; return f"{med(v):.3f} ({min(v):.3f}–{max(v):.3f})"
    oc=[int(r[10]) for r in on]; ocs=f"{int(med(oc))}" if min(oc)==max(oc) else f"{int(med(oc))} ({min(oc)}–{max(oc)})"
    hs=set(r[14] for r in on+off); miss=sum(int(r[11]) for r in on)
    print(f"| {vol[k[0]]} | {k[1]} | {k[2]} | {dev[k[3]]} | {mib(on)} / {mib(off)} | {br(on)} / {br(off)} | {ocs} | {t(on)} | {t(off)} | {med([float(r[12]) for r in on]):.3f} | {'identical' if len(hs)==1 else 'DIFFER'}{'' if miss==0 else ' misses!'} |")
