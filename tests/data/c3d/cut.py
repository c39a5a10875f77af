"""Cuts a C3D file to its first N frames (run once by hand: python3 cut.py IN OUT N):
patches the header's last frame (word 5), POINT:FRAMES and TRIAL:ACTUAL_END_FIELD, keeps the
data of N frames and pads the file to whole 512-byte blocks. Everything else stays byte for
byte, processor format included."""
import struct, sys

def cut(src, dst, n):
    b = bytearray(open(src, 'rb').read())
    pblock = b[0]
    ps = (pblock - 1) * 512
    proc = b[ps + 3]
    e = '>' if proc == 86 else '<'
    def u16(at): return struct.unpack(e + 'H', b[at:at+2])[0]
    def put16(at, v): b[at:at+2] = struct.pack(e + 'H', v)
    def f32(at):
        if proc == 85:
            x = struct.unpack('<f', bytes([b[at+2], b[at+3], b[at], b[at+1]]))[0] / 4
            return x
        return struct.unpack(e + 'f', b[at:at+4])[0]
    def putf32(at, v):
        if proc == 85:
            le = struct.pack('<f', v * 4)
            b[at:at+4] = bytes([le[2], le[3], le[0], le[1]])
        else:
            b[at:at+4] = struct.pack(e + 'f', v)
    npts, nanalog, first, last = u16(2), u16(4), u16(6), u16(8)
    scale = f32(12)
    dstart = (u16(16) - 1) * 512
    size = 2 if scale > 0 else 4
    frame = (4 * npts + nanalog) * size
    assert first + n - 1 <= last
    put16(8, first + n - 1)
    # parameters
    groups = {}
    at = ps + 4
    patched = []
    stop = max(ps + b[ps + 2] * 512, dstart)
    while at + 2 <= stop:
        ln = struct.unpack('b', b[at:at+1])[0]; gid = struct.unpack('b', b[at+1:at+2])[0]
        if ln == 0 or gid == 0: break
        name = bytes(b[at+2:at+2+abs(ln)]).decode('latin-1').upper()
        op = at + 2 + abs(ln)
        nxt = struct.unpack(e + 'h', b[op:op+2])[0]
        if gid < 0:
            groups[-gid] = name
        else:
            kind = struct.unpack('b', b[op+2:op+3])[0]; nd = b[op+3]
            dims = list(b[op+4:op+4+nd]); data = op + 4 + nd
            key = groups.get(gid, '?') + ':' + name
            if key == 'POINT:FRAMES':
                if kind == 2: put16(data, n)
                elif kind == 4: putf32(data, float(n))
                patched.append(key)
            if key == 'TRIAL:ACTUAL_END_FIELD' and kind == 2:
                last_kept = first + n - 1
                put16(data, last_kept % 65536); put16(data + 2, last_kept // 65536)
                patched.append(key)
        if nxt <= 0: break
        at = op + nxt
    out = b[:dstart + n * frame]
    out += bytes((-len(out)) % 512)
    open(dst, 'wb').write(out)
    print(dst, len(out), 'bytes; patched', patched, 'first', first, 'frames', n)

cut(sys.argv[1], sys.argv[2], int(sys.argv[3]))
