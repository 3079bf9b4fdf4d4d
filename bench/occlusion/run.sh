#!/bin/bash
# Occlusion measurements: brickcast render, data mode, 512², R rounds (default 5), settings interleaved;
# writes $D/results.tsv (summarise with bench/occlusion/table.py).
B=${B:-./target/release/brickcast}; D=${D:-/tmp/occ}; R=${R:-5}  # D holds cthead.bcs and lidc2.bcs
out=$D/results.tsv; : > $out
for round in $(seq 1 $R); do
 for vol in cthead lidc2; do
  for view in 0,0,1 1,1,1; do
   for tf in default bone; do
    if [ $tf = default ]; then T=""; else T="--tf docs/examples/$vol-bone-opaque.tf"; fi
    for dev in cold throttle budget; do
     case $dev in cold) I="--cold";; throttle) I="--io-throttle 100MB";; budget) I="--io-throttle 100MB --memory 2MiB";; esac
     for occ in on off; do
      if [ $occ = on ]; then O=""; else O="--no-occlusion"; fi
      tag=$vol-$view-$tf-$dev-$occ
      $B render $D/$vol.bcs -o $D/img-$tag.png --out-npy $D/img-$tag.npy --size 512x512 --view $view $T $I $O --stats-json $D/s.json >/dev/null 2>&1 || echo FAIL $tag
      python3 -c "import json,hashlib; s=json.load(open('$D/s.json')); h=hashlib.md5(open('$D/img-$tag.npy','rb').read()).hexdigest()[:8]; print('\t'.join(map(str,['$vol','$view','$tf','$dev','$occ',$round,s['total_s'],s['bytes_read'],s['bricks_read'],s['bricks_skipped'],s['bricks_occluded'],s['occlusion_misses'],s['reach_s'],s['render_busy_s'],h])))" >> $out
     done
    done
   done
  done
 done
done
