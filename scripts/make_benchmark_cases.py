#!/usr/bin/env python3
"""Writes the control benchmark's case files (issue 7): one scenario per condition, each
with the same roster of controllers."""
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "python" / "coopctl" / "scenarios" / "benchmark"
ROSTER = '''
# The roster every case compares (the same in every file of the benchmark).
[[controllers]]
kind = "pd"
label = "pd"
[controllers.gains]

[[controllers]]
kind = "computed_torque"
label = "computed-torque"
[controllers.gains]

[[controllers]]
kind = "robust"
label = "robust"
[controllers.gains]

[[controllers]]
kind = "adaptive"
label = "adaptive"
[controllers.gains]

# The law as printed (eqs. 50-57, stable sign of 57); expect: its outcome measured on this case.
[[controllers]]
kind = "adaptive_robust"
label = "ar-paper"
expect = "{expect}"
[controllers.gains]

[[controllers]]
kind = "adaptive_robust"
label = "ar-sampled"
[controllers.gains]
preset = "sampled"

[[controllers]]
kind = "adaptive_robust"
label = "ar-discrete"
[controllers.gains]
preset = "discrete"
'''

def case(name, description, *, disturbance="", uncertainty="payload_mass = 0.8\nlink_mass = 0.9",
         control_period=0.001, plant_step=0.0005, noise="", expect="fails", duration=10.0, system=""):
    text = f'''# Control benchmark case "{name}" (coopctl bench-control; README, "Does the
# adaptive-robust law keep its promises?"). The paper's path and initial error; T = {duration:g} s
# so that the hold phase after the 4 s path is long enough to judge tracking.

[scenario]
name = "{name}"
description = "{description}"
system = "paper"
gravity = 9.81
{system}
[trajectory]
kind = "quintic"
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
end = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
duration = 4.0

[initial]
error = [0.005, 0.0, -0.005, 0.02, -0.02, 0.0]

[simulation]
duration = {duration:g}
plant_step = {plant_step:g}
control_period = {control_period:g}
log_period = 0.01

{disturbance or "[disturbance]" + chr(10) + 'kind = "none"'}

[uncertainty]
{uncertainty}
{noise}{ROSTER.format(expect=expect)}'''
    (OUT / f"{name}.toml").write_text(text)

PAPER_D = '[disturbance]\nkind = "paper"\namplitude = {a}'
case("paper", "The paper scenario (T = 5 s, disturbance 0.1 sin(pi t/T), controller model: plate 0.2 kg, links 10 % light)", duration=5.0,
     disturbance=PAPER_D.format(a=0.1))
case("exact", "No disturbance, exact controller model: asymptotic tracking", uncertainty="payload_mass = 1.0")
for a, tag in ((0.1, "0.1"), (0.5, "0.5"), (1.0, "1.0")):
    case(f"paper-disturbance-{tag}", f"The paper's multiplicative disturbance at amplitude {a}, uncertain model",
         disturbance=PAPER_D.format(a=a))
case("additive", "Additive bounded disturbance: 1 N m at 2 Hz on every joint (robot 2's in antiphase, so it moves the plate) and a 0.5 N m step at 5 s",
     disturbance='[disturbance]\nkind = "none"\n\n[[disturbance.terms]]\nkind = "sinusoid"\namplitude = [1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, -1.0]\nfrequency = 2.0\n\n[[disturbance.terms]]\nkind = "step"\namplitude = [0.5, 0.5, 0.5, 0.5, 0.5, -0.5, -0.5, -0.5, -0.5, -0.5]\nat = 5.0')
# The plant's plate F times the paper's 0.25 kg (the paper's size: inertia F times too),
# the controller believing the paper's plate: a plate small beside the arms changes M_bar
# by under 0.05 %, so the mass itself must grow for the case to test anything.
for f in (4, 10):
    case(f"heavy-plate-{f}", f"A {0.25 * f:g} kg plate, {f} times what the controller believes (the paper's 0.25 kg)",
         system=f"\n[system.plate]\nmass = {0.25 * f:g}\n", uncertainty=f"payload_mass = {1 / f:g}\npayload_inertia = {1 / f:g}")
case("noise", "Measurement noise (seeded): 10 um / 10 urad on positions, 1 mm/s / 1 mrad/s on velocities; uncertain model",
     noise="\n[measurement_noise]\nposition = 1e-5\nvelocity = 1e-3\nseed = 7\n")
for hz, cp, ps in ((500, 0.002, 0.0005), (1000, 0.001, 0.0005), (2000, 0.0005, 0.0005), (5000, 0.0002, 0.0002)):
    # The printed law fails up to 2 kHz and completes (chattering) at 5 kHz.
    case(f"rate-{hz}hz", f"The paper's conditions at {hz} Hz control", disturbance=PAPER_D.format(a=0.1),
         control_period=cp, plant_step=ps, expect="completes" if hz >= 5000 else "fails")
print(sorted(p.name for p in OUT.glob("*.toml")))
