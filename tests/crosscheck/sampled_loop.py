# Independent cross-check (python-control 0.10.2, numpy): the thesis ZN-PI and ISE-PI
# sampled-data loops at 50 kHz on A(s) G(s) H with G = Eq 3.15. Golden values of
# crates/control/tests/sampled.rs come from this script.
import control as ct, numpy as np
A=ct.tf([1.374e9],[1,51900,1.374e9])
G=ct.tf([-307.4,-5.294e7,-1.867e11,-3.105e16],[1,1552,2.953e9,1.487e12,6.37e17])
Ts=20e-6
P=ct.c2d(ct.ss(A*G*(-1)),Ts,'zoh')
Ad,Bd,Cd,Dd=[np.asarray(m) for m in (P.A,P.B,P.C,P.D)]
def run(kp,ki,N,lo=-np.inf,hi=np.inf):
    x=np.zeros((Ad.shape[0],1)); xi=0; ys=[]; us=[]
    for kk in range(N):
        ym=(Cd@x).item(); e=1-ym
        u=kp*e+xi
        us.append(min(max(u,lo),hi))
        if not ((u>hi and ki*e>0) or (u<lo and ki*e<0)): xi+=ki*Ts*e
        x=Ad@x+Bd*us[-1]; ys.append(ym)
    return np.array(ys),np.array(us)
y,u=run(0.864,2894,5000)
print([float("%.12g"%y[k]) for k in (10,100,1000,4999)])
print("umax",u.max(),"umin",u.min())
y,u=run(3030.85,0.10,2500,-50,500)
print("ise-pi sat", [float("%.6g"%y[k]) for k in (10,100,1000,2499)], u.min(), u.max(), np.mean((u<=-50)|(u>=500)))
