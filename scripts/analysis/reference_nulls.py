#!/usr/bin/env python3
"""Reference-null experiment for the ambient-echo lock (docs/results/eval-findings.md).

Re-implements the beam method's cross-spectrum (differential beams, SCOT, 8-frame CSD average)
in numpy and compares, per 8-frame window, whether the highest delay-series peak sits at the true
echo lag for: the estimator's current series (reference beam nulled on the wall, even part
removed), and the minimum over reference beams nulled at several rear-side directions (an echo of
the propellers has the same height in all of them; an echo of any other source does not), with
the full series or with the even part removed only near zero lag.

Usage: scripts/analysis/reference_nulls.sh (renders the scenes with `propsonar simulate`).
"""
import math
import sys
import wave

import numpy as np

def rd(p):
    w = wave.open(p); n = w.getnframes(); x = np.frombuffer(w.readframes(n), dtype=np.int16).reshape(-1, w.getnchannels()).astype(float)/32768
    return x[:,0], x[:,1]
c=343.0; fs=44100; N=2048; s=0.015
p=np.array([s/2,-s/2]); k=np.arange(N//2+1); w=2*np.pi*k*fs/N
def a(kappa): return np.exp(1j*np.outer(w, p*kappa/c))
band=(k*fs/N>300)&(k*fs/N<10000)
def csd(path, frames=8):
    x1,x2=rd(path); nf=len(x1)//N
    X1=np.fft.rfft(x1[:nf*N].reshape(nf,N)*np.hanning(N+1)[:-1],axis=1)
    X2=np.fft.rfft(x2[:nf*N].reshape(nf,N)*np.hanning(N+1)[:-1],axis=1)
    return [(np.mean(abs(X1[i:i+frames])**2,0), np.mean(abs(X2[i:i+frames])**2,0), np.mean(X1[i:i+frames]*np.conj(X2[i:i+frames]),0)) for i in range(20, nf-frames, 4)]
def beam(R, kn, kv=-1.0, ku=1.0, eps2=0.0025):
    R11,R22,R12=R
    au,av,an=a(ku),a(kv),a(kn)
    gw=av[:,1]*au[:,0]-av[:,0]*au[:,1]; cw=np.conj(gw)/(abs(gw)**2+eps2)
    gp=an[:,1]*av[:,0]-an[:,0]*av[:,1]; cp=np.conj(gp)/(abs(gp)**2+eps2)
    h=np.stack([av[:,1]*cw,-av[:,0]*cw],1); q=np.stack([an[:,1]*cp,-an[:,0]*cp],1)
    C=h[:,0]*np.conj(q[:,0])*R11+h[:,1]*np.conj(q[:,1])*R22+h[:,0]*np.conj(q[:,1])*R12+h[:,1]*np.conj(q[:,0])*np.conj(R12)
    pw=abs(h[:,0])**2*R11+abs(h[:,1])**2*R22+2*np.real(h[:,0]*np.conj(h[:,1])*R12)
    pp=abs(q[:,0])**2*R11+abs(q[:,1])**2*R22+2*np.real(q[:,0]*np.conj(q[:,1])*R12)
    return C, pw, pp
def series(R, nulls, odd):
    C1,pw,pp=beam(R,1.0); den=np.sqrt(np.maximum(pw*pp,1e-30))
    out=[]
    for kn in [1.0]+nulls:
        C,_,_=beam(R,kn); W=np.where(band,C/den,0)
        if odd: W=1j*W.imag
        out.append(np.fft.irfft(W,N))
    return np.min(np.array(out),0)


def near_odd(S, L):
    n = len(S)
    out = S.copy()
    for t in range(0, 2 * L):
        tap = 1.0 if t < L else 0.5 * (1 + np.cos(np.pi * (t - L) / L))
        out[t] = S[t] - tap * S[(n - t) % n]
    return out


def series2(R, nulls, mode):
    C1, pw, pp = beam(R, 1.0)
    den = np.sqrt(np.maximum(pw * pp, 1e-30))
    out = []
    for kn in [1.0] + nulls:
        C, _, _ = beam(R, kn)
        W = np.where(band, C / den, 0)
        if mode == "odd":
            W = 1j * W.imag
        S = np.fft.irfft(W, N)
        if mode == "near":
            S = near_odd(S, 30)
        out.append(S)
    return np.min(np.array(out), 0)


def lag_of(d):
    """Mean echo lag (samples) of the front propeller pair of the paper vehicle at wall distance d."""
    lags = []
    for m in [0.0075, -0.0075]:
        px = -0.3575
        direct = math.hypot(m - px, 0.16)
        img = math.hypot(2 * d - px - m, 0.16)
        lags.append((img - direct) / 343 * 44100)
    return np.mean(lags)


VARIANTS = [
    ("current (wall null, even part removed)", [], "odd"),
    ("min over nulls 1,-0.7,-0.4,0 (full series)", [-0.7, -0.4, 0.0], "full"),
    ("min over nulls 1,-0.7,-0.4,0 (even part removed near 0)", [-0.7, -0.4, 0.0], "near"),
    ("min over nulls 1,-0.6,-0.3 (even part removed near 0)", [-0.6, -0.3], "near"),
]

if __name__ == "__main__":
    lags = np.arange(20, 700)
    print("| scene | " + " | ".join(v[0] for v in VARIANTS) + " |")
    print("|---" * (len(VARIANTS) + 1) + "|")
    for arg in sys.argv[1:]:
        path, d = arg.split(":")
        R_list = csd(path)
        true = lag_of(float(d))
        cells = []
        for _, nulls, mode in VARIANTS:
            hits = 0
            ps = []
            for R in R_list:
                S = series2(R, nulls, mode)
                pk = lags[np.argmax(S[lags])]
                side = np.delete(S[lags], np.arange(max(0, pk - 20 - 8), pk - 20 + 8))
                ps.append((S[pk] - side.mean()) / side.std())
                hits += abs(pk - true) <= 3
            cells.append(f"{hits}/{len(R_list)} at the echo, PSR {np.median(ps):.1f}")
        print(f"| {path.split('/')[-1]} | " + " | ".join(cells) + " |")
