"""Reference values for fesknee's C3D tests from two independent readers, ezc3d and the
Python c3d package (run once by hand: pip install ezc3d==1.7.2 c3d==0.6.0; python3
reference.py). Writes reference/*.txt beside this script."""
import ezc3d, c3d, numpy as np, sys
import os
D = os.path.dirname(os.path.abspath(__file__)) + '/'
def pyc3d(fn):
    r = c3d.Reader(open(fn, 'rb'))
    P = []; A = []
    for i, pts, an in r.read_frames():
        p = pts[:, :3].astype(float).copy(); p[pts[:, 3] < 0] = np.nan; P.append(p); A.append(an)
    return np.array(P), np.concatenate([a.T for a in A]).T
def ez(fn):
    E = ezc3d.c3d(fn)
    return E, E['data']['points'][:3].transpose(2, 1, 0), E['data']['analogs'][0]
def g(v): return '-' if np.isnan(v) else '%.9g' % v
def write(out, rows, note):
    with open(out, 'w') as f:
        f.write(note)
        f.write('# One series a line: point LABEL AXIS (X, Y, Z; - where the point is invalid), or\n'
                '# analog LABEL STEP (every STEP-th sample from the first), then the values; a space in a\n'
                '# label is written _.\n')
        for r in rows: f.write(' '.join(r) + '\n')
def rows_of(E, P, A, points=None, analogs=None, every=1):
    pl = E['parameters']['POINT']['LABELS']['value'] if P.shape[1] else []
    al = E['parameters']['ANALOG']['LABELS']['value']
    rows = []
    for j, l in enumerate(pl[:P.shape[1]]):
        if points is not None and l not in points: continue
        for k, axis in enumerate('XYZ'):
            rows.append(['point', l.replace(' ', '_'), axis] + [g(v) for v in P[:, j, k]])
    for c, l in enumerate(al[:A.shape[0]]):
        if analogs is not None and l not in analogs: continue
        step = 1 if analogs is None or l == analogs[0] else every
        rows.append(['analog', l.replace(' ', '_'), str(step)] + [g(v) for v in A[c, ::step]])
    return rows
ver = '# ezc3d %s; c3d (Python) %s\n' % (ezc3d.__version__ if hasattr(ezc3d,'__version__') else '1.7.2', c3d.__version__)
for kind, files in [('int', ['pc', 'sgi']), ('dec_int', ['dec']), ('real', ['pc', 'dec', 'sgi'])]:
    dtype = 'int' if 'int' in kind else 'real'
    ezfiles = [f for f in files if f != 'sgi']
    E, P, A = ez(D + '%s_%s.c3d' % (ezfiles[0], dtype))
    for other in ezfiles[1:]:
        _, P2, A2 = ez(D + '%s_%s.c3d' % (other, dtype))
        assert np.array_equal(P, P2, equal_nan=True) and np.array_equal(A, A2)
    Pp, Ap = pyc3d(D + '%s_%s.c3d' % (ezfiles[0], dtype))
    assert np.nanmax(np.abs(Pp - P)) < 1e-4 and np.max(np.abs(Ap - A)) < 1e-4
    if 'sgi' in files:
        Ps, As = pyc3d(D + 'sgi_%s.c3d' % dtype)
        assert np.array_equal(Pp, Ps, equal_nan=True) and np.array_equal(Ap, As)
    names = ', '.join('%s_%s.c3d' % (f, dtype) for f in files)
    write(D + 'reference/sample02_%s.txt' % kind, rows_of(E, P, A),
          '# Every point (X, Y, Z; empty where invalid) and analog sample of %s,\n'
          '# as ezc3d reads %s%s.\n'
          % (names, ' and '.join('%s_%s.c3d' % (f, dtype) for f in ezfiles),
             ' and the Python c3d package reads sgi_%s.c3d (ezc3d does not read MIPS files; c3d\n'
             '# agrees with ezc3d within 1e-4 on the others, float32 rounding of the scaling)' % dtype
             if 'sgi' in files else ' (the Python c3d package agrees within 1e-4)') + ver)
E, P, A = ez(D + 'cgm24_walking_excerpt.c3d')
Pp, Ap = pyc3d(D + 'cgm24_walking_excerpt.c3d'); assert np.nanmax(np.abs(Pp - P)) < 1e-4
write(D + 'reference/cgm24_walking.txt',
      rows_of(E, P, A, points=['LKneeAngles', 'RKneeAngles']),
      '# The knee angles (every frame, X Y Z) and every analog sample of cgm24_walking_excerpt.c3d,\n'
      '# as ezc3d reads them (the Python c3d package agrees within 1e-4).\n' + ver)
E, P, A = ez(D + 'mega_isokinetic_excerpt.c3d')
write(D + 'reference/mega_isokinetic.txt',
      rows_of(E, P, A, analogs=['Angle', 'Vastus medialis', 'Vastus lateralis', 'Torque'], every=50),
      '# Every sample of the analog channel Angle and every 50th of the others in\n'
      '# mega_isokinetic_excerpt.c3d, as ezc3d reads them (the Python c3d package cannot read\n'
      '# this file: its parameter section overruns the one block its header counts).\n' + ver)
