#!/usr/bin/env python3
"""Write the CSV fixtures of tests/fixtures the way other tools write records, from the
first 1024 samples of tests/fixtures/ident_4k.csv (see make_ros2_fixtures.py for how
that CSV is made; 50 kHz, columns time_s, voltage_v, output_um).

Each file is written by the tool's own library where one exists here (pandas), else by
numpy/the standard library reproducing that tool's documented output format:

| file | as written by |
|---|---|
| csv_pandas_index.csv | pandas `DataFrame.to_csv(path)`: the unnamed row-index column first, headers `t_s`, `u [V]`, `y [um]` |
| csv_pandas_quoted_ms.csv | pandas `to_csv(index=False, quoting=csv.QUOTE_NONNUMERIC)`: quoted headers `time_ms`, `voltage_v`, `output_um` |
| csv_matlab_timetable.csv | MATLAB `writetable(TT)` of a timetable: `Time,u,y`, times as `2e-05 sec` durations, 15 significant digits |
| csv_matlab_writematrix.csv | MATLAB `writematrix([u y])`: no header, no time, 15 significant digits |
| csv_labview.txt | LabVIEW "Write To Spreadsheet File" with format `%.6f`: tab-separated, CRLF, a header row `Time\tVoltage\tPosition` written first |
| csv_excel_de.csv | Excel "CSV UTF-8" in a decimal-comma locale: byte-order mark, `;`, decimal commas, CRLF, 15 significant digits, header `Time [s];u [V];y [um]` |
| csv_trailing_commas.csv | a spreadsheet export with an empty last column: `t [s],u,y,` and a `,` ending every line |

Usage (from the repository root):
    pip install pandas numpy
    python3 tests/crosscheck/make_csv_fixtures.py

The output is deterministic; make_ros2_fixtures.py runs this too.
"""
import csv
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fixtures"
N = 1024
FS_HZ = 50_000


def samples():
    # Read with the standard library: every value exactly as the file has it.
    with open(OUT / "ident_4k.csv") as f:
        rows = list(csv.DictReader(f))[:N]
    u = np.array([float(r["voltage_v"]) for r in rows])
    y = np.array([float(r["output_um"]) for r in rows])
    return np.arange(N) / FS_HZ, u, y


def g15(x):
    """MATLAB's and Excel's 15 significant digits."""
    return "%.15g" % x


def main():
    t, u, y = samples()
    # pandas, as most Python users save a DataFrame.
    pd.DataFrame({"t_s": t, "u [V]": u, "y [um]": y}).to_csv(
        OUT / "csv_pandas_index.csv", lineterminator="\n")
    pd.DataFrame({"time_ms": t * 1e3, "voltage_v": u, "output_um": y}).to_csv(
        OUT / "csv_pandas_quoted_ms.csv", index=False, quoting=csv.QUOTE_NONNUMERIC,
        lineterminator="\n")
    # MATLAB writetable(timetable(seconds(t), u, y)): durations with their unit.
    with open(OUT / "csv_matlab_timetable.csv", "w", newline="") as f:
        f.write("Time,u,y\n")
        for k in range(N):
            f.write(f"{g15(t[k])} sec,{g15(u[k])},{g15(y[k])}\n")
    # MATLAB writematrix([u y]): numbers only.
    with open(OUT / "csv_matlab_writematrix.csv", "w", newline="") as f:
        for k in range(N):
            f.write(f"{g15(u[k])},{g15(y[k])}\n")
    # LabVIEW Write To Spreadsheet File (format %.6f, tab, Windows line ends).
    with open(OUT / "csv_labview.txt", "w", newline="") as f:
        f.write("Time\tVoltage\tPosition\r\n")
        np.savetxt(f, np.column_stack([t, u, y]), fmt="%.6f", delimiter="\t",
                   newline="\r\n")
    # Excel, German locale, "CSV UTF-8 (comma delimited)" (which uses ';' there).
    with open(OUT / "csv_excel_de.csv", "w", encoding="utf-8-sig", newline="") as f:
        f.write("Time [s];u [V];y [um]\r\n")
        for k in range(N):
            cells = [g15(v).replace(".", ",") for v in (t[k], u[k], y[k])]
            f.write(";".join(cells) + "\r\n")
    # An empty last column: a separator ends every line.
    with open(OUT / "csv_trailing_commas.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t [s]", "u", "y", ""])
        for k in range(N):
            w.writerow([repr(float(t[k])), repr(float(u[k])), repr(float(y[k])), ""])
    for p in sorted(OUT.glob("csv_*")):
        print(f"{p.relative_to(ROOT)}: {p.stat().st_size} bytes")


if __name__ == "__main__":
    main()
