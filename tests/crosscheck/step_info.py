# Independent cross-check (python-control 0.10.2, numpy) of the step metrics of
# `piezoctl tune --method manual --kp 0.96 --ki 0` (a P-only loop on the thesis plant
# A(s) G(s) H, Eqs 5.2, 3.15, H = -1): python-control's `step_info` on the same
# responses, with its own default final value. Golden values of tests/e2e/tune.rs
# (`p_only_step_metrics_are_step_info_s`) come from this script.
#
# - the 50 kHz sampled loop: ZOH plant, u_k = kp (r - y_k), y_k = C x_k, 5 ms
#   (250 samples from t = 0): `step_info(y, t)` takes the last sample as final value;
# - the continuous loop r -> H y = kp H P / (1 + kp H P) on 40 001 points over 5 ms:
#   `step_info(y, t, yfinal=dcgain)`, the final value `step_info(sys)` takes.
import control as ct, numpy as np, json

A = ct.tf([1.374e9], [1, 51900, 1.374e9])
G = ct.tf([-307.4, -5.294e7, -1.867e11, -3.105e16], [1, 1552, 2.953e9, 1.487e12, 6.37e17])
H = -1.0
kp, Ts, dur = 0.96, 20e-6, 5e-3

P = ct.c2d(ct.ss(A * G * H), Ts, 'zoh')
Ad, Bd, Cd = [np.asarray(m) for m in (P.A, P.B, P.C)]
n = int(round(dur / Ts))
x = np.zeros((Ad.shape[0], 1)); y = []
for k in range(n):
    yk = (Cd @ x).item(); y.append(yk)
    x = Ad @ x + Bd * (kp * (1.0 - yk))
t = np.arange(n) * Ts
s = ct.step_info(np.array(y), t)

cl = ct.feedback(kp * ct.ss(A * G * H), 1)
tc = np.linspace(0, dur, 40001)
yc = ct.step_response(cl, tc).outputs
c = ct.step_info(yc, tc, yfinal=cl.dcgain())

keys = ("RiseTime", "SettlingTime", "Overshoot", "Peak", "PeakTime", "SteadyStateValue")
print(json.dumps({"sampled": {k: float(s[k]) for k in keys},
                  "continuous": {k: float(c[k]) for k in keys}}, indent=1))

# With the piezoctl binary as argument (CI: `python3 tests/crosscheck/step_info.py
# target/debug/piezoctl`): check piezoctl's figures against these. Overshoot, peak and
# final value to 2e-5 relative; times to one sample period (python-control takes
# crossings at samples, piezoctl interpolates between them).
import subprocess, sys
if len(sys.argv) > 1:
    out = subprocess.run([sys.argv[1], "tune", "--method", "manual", "--kp", "0.96", "--ki", "0",
                          "--json"], check=True, capture_output=True, text=True).stdout
    st = json.loads(out)["report"]["step"]
    pairs = [(st["metrics"]["step"], s, Ts), (st["continuous"], c, dur / 40000)]
    for got, want, dt in pairs:
        for a, b in (("overshoot_pct", "Overshoot"), ("peak", "Peak"), ("final_value", "SteadyStateValue")):
            assert abs(got[a] - want[b]) <= 2e-5 * abs(want[b]), (a, got[a], want[b])
        for a, b in (("rise_time_s", "RiseTime"), ("settling_time_s", "SettlingTime"), ("peak_time_s", "PeakTime")):
            if a == "settling_time_s" and got[a] is None:
                # piezoctl: "does not settle within the run" where python-control's last
                # band exit lies in the run's last 5 % (control::stepinfo::SETTLED_SHARE).
                assert want[b] >= 0.95 * dur - dt, (a, got[a], want[b])
                continue
            assert abs(got[a] - want[b]) <= dt * (1 + 1e-9), (a, got[a], want[b])
    print("piezoctl agrees with python-control step_info")
