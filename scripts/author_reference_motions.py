#!/usr/bin/env python3
"""How the numbers of sim-core's built-in reference motions were derived (standard library only).

`sim-core/src/task/reference/builtin.rs` stores each cyclic motion as Fourier coefficients per
coordinate. They come from the keypoint tables below (percent of the cycle -> angle in degrees),
which were read from published normative curves; the sources are cited beside each table. The
recordings in ../shared/data/gaits are NOT used here: they are only the check
(`sim-core/tests/reference_builtin.rs`).

Derivation of a joint's coefficients:

1. the keypoints (the 100 % point equals the 0 % point) are joined by a periodic cubic spline
   (C2, through every keypoint);
2. the spline is sampled at M = 720 equal phase steps;
3. its discrete Fourier coefficients up to K = 8 harmonics are taken:
   value(phi) = mean + sum_k a_k cos(2 pi k phi) + b_k sin(2 pi k phi), phi in cycles;
4. everything is converted to radians and printed with 6 decimals (1e-6 rad).

One correction for the planar model: its pelvis cannot rotate about the vertical, so for the
same stride its hips must sweep further than a 3-D subject's. The hip excursion of each gait is
therefore scaled about its mean by the factor (WALK_HIP_SCALE, RUN_HIP_SCALE; in builtin.rs
WALK_HIP_EXCURSION_SCALE, RUN_HIP_EXCURSION_SCALE) at which the
default model's stance foot slides least at the motion's speed and period: the RMS horizontal
speed of the heel sphere over 5-35 % and of the toe sphere over 35-57 % of the stride
(walking; running: 3-20 % and 20-35 %), computed with sim-core's kinematics and checked by
`sim-core/tests/reference_builtin.rs` (test `stance_foot_slides_least_at_this_hip_excursion`).
The shapes and the timing stay the literature's.

The pelvis curves are not keypoint tables but one harmonic each, from the cited excursions:

* pelvis_tilt = mean + A cos(2 pi 2 (phi - phi_p)): two posterior-tilt peaks per stride;
* pelvis_ty   = mean + A cos(2 pi 2 (phi - phi_y)): two peaks per stride (mid-stance when
  walking, mid-flight when running);
* pelvis_tx   = speed * t + periodic part, the periodic part being the integral of a forward
  speed fluctuation -dv cos(2 pi 2 (phi - phi_v)) (slowest at mid-stance).

The mean pelvis heights are the model's, not the literature's: the height at which the lower
foot of the default model (Human0914) touches the ground on average over the cycle, computed
with sim-core's kinematics (printed by `cargo test -p sim-core --test reference_builtin --
--nocapture`, test `feet_meet_the_ground`).

The jumps are not Fourier series: their keyframes are generated, so that the ground can produce
them, by `cargo run --release -p sim-core --example author_high_jump` and
`... --example author_repeated_jumps` (sim-core/examples/), from a few postures in builtin.rs.

The hip scale factors and the mean pelvis heights were found with sim-core's kinematics of the
default model, by small exploratory computations that are not part of the repository; the
tests in `sim-core/tests/reference_builtin.rs` check their outcome (least slide, feet on the
ground on average).

Usage: python3 scripts/author_reference_motions.py   (prints the Rust constants and the
largest difference between each Fourier series and its keypoints)
"""
import math

M = 720
K = 8

# ---------------------------------------------------------------------------------------------
# Walking, natural cadence. Source: D. A. Winter, "Biomechanics and Motor Control of Human
# Movement", 4th ed., Wiley 2009 (normative sagittal joint angles, natural cadence, the data of
# Winter 1991 "The Biomechanics and Motor Control of Human Gait: Normal, Elderly and
# Pathological", 2nd ed.), cross-checked with Kadaba, Ramakrishnan & Wootten 1990 (J Orthop Res
# 8:383) for the timing of the extrema. Values read from the published mean curves, +- a few
# degrees (not a digitisation of the tables). Percent of stride from right heel strike.
# Winter's signs: hip flexion +, knee flexion + (the model's knee is the negative of it),
# ankle dorsiflexion +.
WALK_HIP = [(0, 21), (5, 21), (10, 19), (15, 16), (20, 12), (25, 8), (30, 4), (35, 0),
            (40, -4), (45, -8), (50, -11), (54, -12), (58, -9), (62, -4), (66, 2), (70, 8),
            (75, 14), (80, 19), (85, 23), (88, 24), (92, 23.5), (96, 22), (100, 21)]
WALK_KNEE_FLEXION = [(0, 3), (4, 9), (8, 15), (12, 18), (15, 18.5), (18, 17), (22, 14),
                     (26, 10), (30, 7), (35, 5), (40, 4.5), (44, 6), (48, 10), (52, 16),
                     (56, 25), (60, 36), (64, 48), (68, 57), (72, 62), (75, 62), (78, 59),
                     (82, 51), (86, 39), (90, 25), (94, 12), (97, 5), (100, 3)]
WALK_ANKLE = [(0, 0), (3, -3), (6, -6), (9, -6), (12, -3), (16, 0), (20, 3), (25, 5),
              (30, 6.5), (35, 8), (40, 9.5), (45, 10), (48, 9), (52, 5), (56, -2), (60, -11),
              (63, -16), (66, -15), (70, -10), (74, -5), (78, -2), (82, 0), (86, 1), (90, 1),
              (95, 0.5), (100, 0)]
# Pelvis (Kadaba et al. 1990 pelvic tilt: about 3-4 deg total excursion, two cycles per stride;
# posterior-most around loading response and pre-swing): mean -2 deg (slight anterior tilt of
# the model's pelvis-and-trunk), +-1.5 deg, posterior peaks at 15 % and 65 %.
# Vertical: Winter 2009 (COM about 4-5 cm peak to peak, highest at mid-stance): +-2 cm, peaks at
# 30 % and 80 %. Forward speed: +-0.1 m/s around the mean, slowest at mid-stance (30 %, 80 %).
# Hip excursion for the planar model: the table's excursion (36 deg) scaled about its mean by
# the factor at which the default model's stance foot slides least at 1.3 m/s and 1.1 s (see
# the module doc): 1.23, i.e. 44 deg, which is also the clinical normative excursion (Kadaba et
# al. 1990, about 43-45 deg).
WALK_HIP_SCALE = 1.23
WALK = dict(period=1.1, speed=1.3, tilt=(-2.0, 1.5, 0.15), ty=(0.02, 0.30), dv=(0.10, 0.30))

# ---------------------------------------------------------------------------------------------
# Running. Source: T. F. Novacheck, "The biomechanics of running", Gait & Posture 7 (1998)
# 77-95, sagittal joint angles of the running condition (Fig. 7 there), stance about 38-40 % of
# the stride. Values read from the published mean curves, +- about 5 deg; timing of the
# extrema as described in the text (hip extension peaks just after toe-off, knee flexion peaks
# in mid-swing, ankle dorsiflexion peaks in mid-stance, plantarflexion at toe-off). Percent of
# stride from right foot contact.
RUN_HIP = [(0, 30), (5, 28), (10, 24), (15, 18), (20, 12), (25, 6), (30, 0), (35, -6), (40, -10),
           (44, -11), (48, -9), (52, -4), (56, 3), (60, 11), (65, 20), (70, 29), (75, 37),
           (80, 42), (84, 44), (88, 43), (92, 39), (96, 34), (100, 30)]
RUN_KNEE_FLEXION = [(0, 18), (5, 28), (10, 36), (15, 40), (18, 41), (22, 38), (26, 32), (30, 26),
                    (34, 20), (38, 17), (42, 20), (46, 30), (50, 45), (55, 62), (60, 78),
                    (65, 90), (70, 95), (73, 96), (76, 94), (80, 87), (84, 74), (88, 57),
                    (92, 38), (96, 23), (100, 18)]
RUN_ANKLE = [(0, 5), (4, 2), (8, 10), (12, 17), (16, 20), (20, 20), (24, 17), (28, 10), (32, 0),
             (36, -12), (40, -20), (43, -22), (46, -20), (50, -14), (55, -6), (60, 0), (65, 4),
             (70, 6), (75, 7), (80, 7), (85, 6), (90, 5), (95, 5), (100, 5)]
# Pelvis: Novacheck 1998 (pelvis more anteriorly tilted than in walking, a few degrees of
# oscillation at twice the stride frequency): mean -5 deg (trunk lean is part of the model's
# pelvis), +-2 deg, posterior peaks at 15 % and 65 %. Vertical oscillation of running at about
# 3 m/s: 6-8 cm peak to peak (Cavanagh & Lafortune 1980; Novacheck 1998): +-3.5 cm, lowest at
# mid-stance (18 %, 68 %), highest in flight. Forward speed +-0.15 m/s, slowest at mid-stance.
# Hip excursion for the planar model, as for walking: 55 deg scaled by 1.26 to 69 deg, the
# factor at which the model's stance foot slides least at 3.0 m/s and 0.7 s.
RUN_HIP_SCALE = 1.26
RUN = dict(period=0.7, speed=3.0, tilt=(-5.0, 2.0, 0.15), ty=(0.035, 0.43), dv=(0.15, 0.18))

def periodic_spline(points):
    """Periodic cubic spline through (x, y) with x in [0, 1), last point equal to the first."""
    pts = [(x / 100.0, y) for x, y in points]
    assert abs(pts[-1][0] - 1.0) < 1e-12 and pts[-1][1] == pts[0][1], "cycle must close"
    pts = pts[:-1]
    n = len(pts)
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    h = [((xs[(i + 1) % n] - xs[i]) % 1.0) or 1.0 for i in range(n)]
    # Second derivatives m_i: h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = rhs_i.
    a = [[0.0] * n for _ in range(n)]
    rhs = [0.0] * n
    for i in range(n):
        hp, hn = h[i - 1], h[i]
        a[i][(i - 1) % n] += hp
        a[i][i] += 2 * (hp + hn)
        a[i][(i + 1) % n] += hn
        rhs[i] = 6 * ((ys[(i + 1) % n] - ys[i]) / hn - (ys[i] - ys[i - 1]) / hp)
    m = solve(a, rhs)

    def value(x):
        x %= 1.0
        i = max(j for j in range(n) if xs[j] <= x + 1e-15)
        t = (x - xs[i]) % 1.0
        hi = h[i]
        y0, y1 = ys[i], ys[(i + 1) % n]
        m0, m1 = m[i], m[(i + 1) % n]
        return (m0 * (hi - t) ** 3 / (6 * hi) + m1 * t ** 3 / (6 * hi)
                + (y0 / hi - m0 * hi / 6) * (hi - t) + (y1 / hi - m1 * hi / 6) * t)

    return value


def solve(a, b):
    n = len(b)
    a = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(n):
            if r != c:
                f = a[r][c] / a[c][c]
                for k in range(c, n + 1):
                    a[r][k] -= f * a[c][k]
    return [a[i][n] / a[i][i] for i in range(n)]


def fourier(f, k_max=K):
    samples = [f(i / M) for i in range(M)]
    mean = sum(samples) / M
    cos = [2.0 / M * sum(s * math.cos(2 * math.pi * k * i / M) for i, s in enumerate(samples))
           for k in range(1, k_max + 1)]
    sin = [2.0 / M * sum(s * math.sin(2 * math.pi * k * i / M) for i, s in enumerate(samples))
           for k in range(1, k_max + 1)]
    return mean, cos, sin


def series(mean, cos, sin, phi):
    return mean + sum(c * math.cos(2 * math.pi * (k + 1) * phi) + s * math.sin(2 * math.pi * (k + 1) * phi)
                      for k, (c, s) in enumerate(zip(cos, sin)))


def rust(name, coordinate, mean, cos, sin, scale):
    fmt = lambda v: f"{v * scale:.6f}"
    print(f"const {name}: FourierSeries = FourierSeries {{")
    print(f'    coordinate: "{coordinate}",')
    print(f"    mean: {fmt(mean)},")
    print(f"    cosine: &[{', '.join(fmt(c) for c in cos)}],")
    print(f"    sine: &[{', '.join(fmt(s) for s in sin)}],")
    print("};")


def joint(name, coordinate, points, sign=1.0, scale=math.pi / 180.0, unit="deg", amplitude=1.0):
    """Fourier series through the keypoints; `amplitude` scales the excursion about the mean."""
    pts = [(x, sign * y) for x, y in points]
    f = periodic_spline(pts)
    mean, cos, sin = fourier(f)
    worst = max(abs(series(mean, cos, sin, x / 100.0) - y) for x, y in pts)
    print(f"// {coordinate}: largest difference to the keypoints {worst:.4f} {unit}"
          + (f" (before scaling the excursion by {amplitude})" if amplitude != 1.0 else ""))
    cos = [amplitude * c for c in cos]
    sin = [amplitude * s for s in sin]
    rust(name, coordinate, mean, cos, sin, scale)


def one_harmonic(mean, amplitude, peak):
    """mean + amplitude cos(2 pi 2 (phi - peak)) as (mean, cos[2], sin[2])."""
    w = 2 * math.pi * 2 * peak
    return mean, [0.0, amplitude * math.cos(w)], [0.0, amplitude * math.sin(w)]


def pelvis(prefix, p):
    mean, cos, sin = one_harmonic(p["tilt"][0], p["tilt"][1], p["tilt"][2])
    rust(f"{prefix}_PELVIS_TILT", "pelvis_tilt", mean, cos, sin, math.pi / 180.0)
    amplitude, peak = p["ty"]
    # Mean height: the model's (see the module doc); printed as 0 here and set in builtin.rs.
    _, cos, sin = one_harmonic(0.0, amplitude, peak)
    rust(f"{prefix}_PELVIS_TY", "pelvis_ty", 0.0, cos, sin, 1.0)
    # Forward speed speed - dv cos(4 pi (phi - phi_v)); position over one period T:
    # x(phi) = speed T phi - dv T/(4 pi) sin(4 pi (phi - phi_v)).
    dv, slow = p["dv"]
    a = -dv * p["period"] / (4 * math.pi)
    w = 2 * math.pi * 2 * slow
    # sin(4 pi phi - w) = sin(4 pi phi) cos w - cos(4 pi phi) sin w
    rust(f"{prefix}_PELVIS_TX", "pelvis_tx", 0.0, [0.0, -a * math.sin(w)], [0.0, a * math.cos(w)], 1.0)


def main():
    print("// ---- walk (Winter 2009) ----")
    pelvis("WALK", WALK)
    joint("WALK_HIP", "hip_flexion_r", WALK_HIP, amplitude=WALK_HIP_SCALE)
    joint("WALK_KNEE", "knee_angle_r", WALK_KNEE_FLEXION, -1.0)
    joint("WALK_ANKLE", "ankle_angle_r", WALK_ANKLE)
    print("// ---- run (Novacheck 1998) ----")
    pelvis("RUN", RUN)
    joint("RUN_HIP", "hip_flexion_r", RUN_HIP, amplitude=RUN_HIP_SCALE)
    joint("RUN_KNEE", "knee_angle_r", RUN_KNEE_FLEXION, -1.0)
    joint("RUN_ANKLE", "ankle_angle_r", RUN_ANKLE)


if __name__ == "__main__":
    main()
