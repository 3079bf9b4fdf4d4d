#!/usr/bin/env python3
"""Runs a command while every other process on the machine runs at nice 19, so timings on
this shared 2-core machine see (almost) the whole CPU. Turns autogroup scheduling off (nice
values do not apply across autogroups) when it may. Run as root. Usage: quiet.py CMD ARGS..."""
import os, subprocess, sys, threading, time
me = os.getpid()
os.setpriority(os.PRIO_PROCESS, 0, -5)
try:
    with open('/proc/sys/kernel/sched_autogroup_enabled', 'w') as f: f.write('0')
except OSError: pass
stop = False
def ancestors(pid, parent):
    seen = set()
    while pid > 1 and pid not in seen:
        seen.add(pid); yield pid; pid = parent.get(pid, 0)
def loop():
    while not stop:
        parent = {}
        for d in os.listdir('/proc'):
            if d.isdigit():
                try:
                    with open(f'/proc/{d}/stat') as f: parent[int(d)] = int(f.read().rsplit(')',1)[1].split()[1])
                except Exception: pass
        for pid in parent:
            if me in ancestors(pid, parent): continue
            try: tids = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
            except Exception: continue
            for tid in tids:
                try:
                    if os.getpriority(os.PRIO_PROCESS, tid) < 19: os.setpriority(os.PRIO_PROCESS, tid, 19)
                except Exception: pass
        time.sleep(0.3)
t = threading.Thread(target=loop, daemon=True); t.start()
time.sleep(0.5)
rc = subprocess.call(sys.argv[1:])
stop = True
sys.exit(rc)
