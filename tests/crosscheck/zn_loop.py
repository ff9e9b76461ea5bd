# Independent cross-check (python-control 0.10.2): ZN critical gain, margins and step
# metrics of the thesis loop for G = Eq 3.15 (printed) and G = matched d2c of Eq 3.12.
import control as ct, numpy as np
A=ct.tf([1.374e9],[1,51900,1.374e9])
G315=ct.tf([-307.4,-5.294e7,-1.867e11,-3.105e16],[1,1552,2.953e9,1.487e12,6.37e17])
# matched d2c of BJ
b=[-0.0199,0.03581,-0.02098,0.0006357]; f=[1,-2.895,3.862,-2.845,0.9694]
Ts=20e-6
zz=np.roots(b); pz=np.roots(f)
sz=np.log(zz.astype(complex))/Ts; sp=np.log(pz.astype(complex))/Ts
num=np.real(np.poly(sz)); den=np.real(np.poly(sp))
Gd=ct.tf(b,[1]+[0]*0, Ts)
dcd=np.polyval(b,1)/np.polyval(f,1)
k=dcd/(np.polyval(num,0)/np.polyval(den,0))
Gbj=ct.tf(k*num,den)
for name,G in [("315",G315),("bj",Gbj)]:
    L=A*G*(-1)
    # critical gain: margins
    gm,pm,wg,wp=ct.margin(L)
    print(name,"gm",gm,"wg Hz",wg/2/np.pi)
    C=ct.tf([0.864,2894],[1,0])
    Lc=C*L
    gm,pm,wg,wp=ct.margin(Lc); print(" ZN-PI gm dB",20*np.log10(gm),"at",wg/2/np.pi,"pm",pm,"at",wp/2/np.pi)
    T=ct.feedback(Lc,1)
    t=np.arange(0,0.1,2e-6)
    t,y=ct.step_response(T,t)
    print(" step", ct.step_info(y,t,yfinal=1.0))
    # sampled: ZOH plant at 20us, PI forward euler
    P=ct.c2d(ct.ss(A*G*(-1)),Ts,'zoh')
    Ad,Bd,Cd,Dd=[np.asarray(m) for m in (P.A,P.B,P.C,P.D)]
    x=np.zeros((Ad.shape[0],1)); xi=0; N=int(0.1/Ts); ys=[]
    for kk in range(N):
        ym=(Cd@x).item()
        e=1-ym
        u=0.864*e+xi
        xi+=2894*Ts*e
        x=Ad@x+Bd*u
        ys.append(ym)
    ts=np.arange(N)*Ts
    print(" sampled", ct.step_info(np.array(ys),ts,yfinal=1.0))
