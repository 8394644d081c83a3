import numpy as np, wave, sys
def rd(p):
    w = wave.open(p); n = w.getnframes(); x = np.frombuffer(w.readframes(n), dtype=np.int16).reshape(-1, w.getnchannels()).astype(float)/32768
    return x[:,0], x[:,1]
c=343.0; fs=44100; N=2048; s=0.015
x1,x2 = rd(sys.argv[1])
# mic positions: front +s/2, rear -s/2 along x
p=np.array([s/2,-s/2])
k=np.arange(N//2+1); w=2*np.pi*k*fs/N
def a(kappa): return np.exp(1j*np.outer(w, p*kappa/c))  # (bins,2)
nf=len(x1)//N
X1=np.fft.rfft(x1[:nf*N].reshape(nf,N)*np.hanning(N+1)[:-1],axis=1)
X2=np.fft.rfft(x2[:nf*N].reshape(nf,N)*np.hanning(N+1)[:-1],axis=1)
R11=np.mean(abs(X1)**2,0); R22=np.mean(abs(X2)**2,0); R12=np.mean(X1*np.conj(X2),0)
band=(k*fs/N>300)&(k*fs/N<10000)
def beams(kn, kv=-1.0, ku=1.0, eps2=0.0025):
    au,av,an=a(ku),a(kv),a(kn)
    gw=av[:,1]*au[:,0]-av[:,0]*au[:,1]; cw=np.conj(gw)/(abs(gw)**2+eps2)
    gp=an[:,1]*av[:,0]-an[:,0]*av[:,1]; cp=np.conj(gp)/(abs(gp)**2+eps2)
    h=np.stack([av[:,1]*cw,-av[:,0]*cw],1); q=np.stack([an[:,1]*cp,-an[:,0]*cp],1)
    C=h[:,0]*np.conj(q[:,0])*R11+h[:,1]*np.conj(q[:,1])*R22+h[:,0]*np.conj(q[:,1])*R12+h[:,1]*np.conj(q[:,0])*np.conj(R12)
    pw=abs(h[:,0])**2*R11+abs(h[:,1])**2*R22+2*np.real(h[:,0]*np.conj(h[:,1])*R12)
    pp=abs(q[:,0])**2*R11+abs(q[:,1])**2*R22+2*np.real(q[:,0]*np.conj(q[:,1])*R12)
    W=np.where(band, C/np.sqrt(np.maximum(pw*pp,1e-30)),0)
    return W
for kn in [1.0, 0.2, -0.55]:
    W=beams(kn)
    full=np.fft.irfft(W, N)
    odd=np.fft.irfft(1j*W.imag, N)
    lags=np.arange(20,700)
    for name,sig in [('full',full),('odd',odd)]:
        top=lags[np.argsort(sig[lags])[::-1][:3]]
        neg=np.array([sig[N-l] for l in lags]); topn=lags[np.argsort(neg)[::-1][:2]]; topnn=lags[np.argsort(-neg)[::-1][:2]]
        print(f"null {kn:5} {name}: top +lags {top} vals {np.round(sig[top]*1e3,1)} | neg-lag max at {topn} {np.round(neg[topn-20]*1e3,1)} min at {topnn} {np.round(neg[topnn-20]*1e3,1)}")
