#!/usr/bin/env python3
"""Writes hostile runs for scripts/same-outputs.sh: a simulated run
(`rlg-sfc simulate --revolutions 3000 --seed 5`, given as SIM.csv) with
defects mixed at random (missed and extra triggers, spikes, opposite pairs,
counter resets, gaps, rows written twice, invalid values, partial rows,
period outliers, wrong time stamps, rate steps) in five column forms, and
whole-run defects (reversed, shuffled, concatenated, doubled, cumulative
rate, a fast turntable, many spikes, too few rows). Seeded: the same files
every time.

Usage: hostile_runs.py SIM.csv OUT_DIR
"""
import os
import random
import sys

SIM, OUT = sys.argv[1], sys.argv[2]
os.makedirs(OUT, exist_ok=True)
src = [l.strip().split(',') for l in open(SIM) if l[0].isdigit()]
rows = [(float(t), float(p), int(c)) for t, p, c in src]
KN = 2.1442501069


def rate_of(p, c):
    """Eq. (4): the output rate (deg/h) of a row of period p and count c."""
    return (c / KN - 1296000) / p


# Each column form: its header and one row's cells from (t, p, c).
FORMS = {
    'tpc': ('time_s,period_s,count', lambda t, p, c: f'{t:.7f},{p:.7f},{c}'),
    'pc': ('period_s,count', lambda t, p, c: f'{p:.7f},{c}'),
    'tc': ('time_s,count', lambda t, p, c: f'{t:.7f},{c}'),
    'tr': ('time_s,rate_deg_h', lambda t, p, c: f'{t:.7f},{rate_of(p, c):.6f}'),
    'pr': ('period_s,rate_deg_h', lambda t, p, c: f'{p:.7f},{rate_of(p, c):.6f}'),
}


def write(name, rows, form='tpc', kn=True):
    header, cells = FORMS[form]
    with open(os.path.join(OUT, f'{name}.csv'), 'w') as f:
        if kn:
            f.write(f'# kn = {KN}\n')
        f.write(header + '\n')
        for t, p, c in rows:
            f.write(cells(t, p, c) + '\n')


def defect(rows, rng, kinds):
    r = list(rows)
    for kind in kinds:
        k = rng.randrange(50, len(r) - 50)
        t, p, c = r[k]
        if kind == 'missed':
            t2, p2, c2 = r[k+1]; r[k:k+2] = [(t2, p + p2, c + c2)]
        elif kind == 'missed3':
            c3 = sum(x[2] for x in r[k:k+3]); p3 = sum(x[1] for x in r[k:k+3]); r[k:k+3] = [(r[k+2][0], p3, c3)]
        elif kind == 'extra':
            a = rng.uniform(0.2, 0.8); r[k:k+1] = [(t - p*(1-a), p*a, round(c*a)), (t, p*(1-a), c - round(c*a))]
        elif kind == 'spike':
            r[k] = (t, p, c + rng.choice([-1, 1]) * rng.randint(30, 3000))
        elif kind == 'pair':
            e = rng.randint(50, 2000); r[k] = (t, p, c + e); t2, p2, c2 = r[k+1]; r[k+1] = (t2, p2, c2 - e)
        elif kind == 'reset':
            r[k] = (t, p, rng.choice([0, -5, c // 3, c * 3]))
        elif kind == 'gap':
            m = rng.choice([2, 4, 9]); shift = sum(x[1] for x in r[k:k+m]); r = r[:k] + [(x[0], x[1], x[2]) for x in r[k+m:]]
            r[k] = (r[k][0], r[k][1], r[k][2])
        elif kind == 'dup':
            r.insert(k, r[k])
        elif kind == 'nan':
            r[k] = (t, float('nan'), c)
        elif kind == 'partial':
            r[k] = (t, p * 0.4, round(c * 0.4))
        elif kind == 'outlier':
            r[k] = (t, p * 1.3, c)
        elif kind == 'stamp':
            r[k] = (t + rng.choice([-0.9, 3.0, 10.0]), p, c)
        elif kind == 'step':
            f = 1 + rng.choice([2e-3, 2e-4, 5e-5])
            r = r[:k] + [(x[0], x[1]*f, x[2]) for x in r[k:]]
    return r
rng = random.Random(7)
allk = ['missed','missed3','extra','spike','pair','reset','gap','dup','nan','partial','outlier','stamp','step']
for i in range(60):
    kinds = [rng.choice(allk) for _ in range(rng.randint(1, 6))]
    form = rng.choice(['tpc', 'pc', 'tc', 'tr', 'pr', 'pc', 'tpc'])
    write(f'mix{i:02d}', defect(rows, rng, kinds), form, kn=rng.random() < 0.7)
# whole-run hostile cases
write('reversed', rows[::-1]); sh = rows[:]; rng.shuffle(sh); write('shuffled', sh)
write('concat', rows[:1500] + [(t - rows[0][0] + rows[0][1], p, c) for t, p, c in rows[:1500]], 'tpc')
write('concat_pc', rows[:1500] + rows[:1500], 'pc')
write('doubled', [x for x in rows for _ in (0, 1)], 'pc')
with open(os.path.join(OUT, 'cumulative.csv'), 'w') as f:
    f.write('period_s,rate_deg_h\n'); a = 0
    for t, p, c in rows: a += 1.0 + 0.01*rng.random(); f.write(f'{p:.7f},{a:.6f}\n')
write('fast', [(t/10, p/10, c) for t, p, c in rows], 'pc')
write('many_bad', defect(rows, rng, ['spike']*200), 'pc')
write('tiny', rows[:5], 'pc'); write('one', rows[:1], 'pc')
