"""Kills a logged run of the paper's example with SIGKILL after 0.5, 2 and 6 s of stepping and with
SIGTERM after 2 s, and checks what `td.read_mcap`, `thermodem recover` and the `mcap` package's
readers make of each file (docs/LOG_FORMAT.md). Usage: python tools/log_kill_check.py DIR"""
import json, os, signal, subprocess, sys, time, warnings
from pathlib import Path
import numpy as np
import thermodem as td
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

SCRIPT = """
import sys, thermodem as td
def progress(done, total):
    if done > 0:
        print("stepping", flush=True)
td.simulate(td.Scene.paper(), t_end=2.5e-1, record_every=100, log=sys.argv[1], progress=progress)
"""
d = Path(sys.argv[1]); d.mkdir(exist_ok=True)

def stream_counts(p):
    counts, chans = {}, set()
    with open(p, "rb") as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                n = type(r).__name__
                if n == "Channel": chans.add(r.id)
                elif n == "Message": counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
        except Exception:
            pass
    return min((counts.get(c, 0) for c in chans), default=0), counts

def indexed(p):
    with open(p, "rb") as f:
        r = make_reader(f)
        try:
            s = r.get_summary()
        except Exception as e:
            return f"no ({type(e).__name__})"
        if s is None: return "no summary"
        return f"yes, {sum(1 for _ in r.iter_messages())} messages"

rows = []
for sig, after in [(signal.SIGKILL, 0.5), (signal.SIGKILL, 2.0), (signal.SIGKILL, 6.0), (signal.SIGTERM, 2.0)]:
    p = d / f"{sig.name}_{after}.mcap"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(p)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "stepping"
    time.sleep(after)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    complete, per = stream_counts(p)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        back = td.read_mcap(p)
    warn = [str(x.message) for x in w]
    out = d / f"{sig.name}_{after}.recovered.mcap"
    rec = subprocess.run([sys.executable, "-m", "thermodem", "recover", str(p), str(out)], capture_output=True, text=True)
    again = td.read_mcap(out)
    ref = td.simulate(td.Scene.paper(), t_end=(back.n_frames + 1) * 100e-9, record_every=100)
    k = back.n_frames
    same = all(np.array_equal(getattr(back, a), getattr(ref, a)[:k]) for a in ("time", "position", "velocity", "pressure", "internal_energy"))
    same2 = all(np.array_equal(getattr(again, a), getattr(back, a)) for a in ("time", "position", "velocity", "pressure", "internal_energy"))
    rows.append(dict(signal=sig.name, after_s=after, exit=proc.returncode, size=p.stat().st_size,
                     stream_reader_msgs_per_channel=sorted(per.values()), complete_frames=complete,
                     read_mcap_frames=k, warning=bool(warn), frames_equal_reference=same,
                     recover_exit=rec.returncode, recovered_frames=again.n_frames, recovered_equal=same2,
                     indexed_reader_original=indexed(p), indexed_reader_recovered=indexed(out)))
    print(json.dumps(rows[-1]), flush=True)
    if warn: print("  warning:", warn[0][:300])
    print("  recover:", rec.stdout.strip().replace("\n", " | ")[:400], rec.stderr.strip()[:200])
