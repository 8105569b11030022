"""Every value the paper publishes, in SI, in one place (Table I, §3.4, §5, Tables II-III).

Nothing here is computed and nothing here is an assumption: each constant is a number printed in the
paper, converted to SI, with the place it is printed.  Every other module imports the published values
from here.  Values the paper does *not* give (sample time, boundary layer, torque limit, latency...) are
assumptions and live with the code that needs them, each with its reason.
"""

from __future__ import annotations

import math

#: Number of legs (motors, input links, couplers, platform joints) of a 6-RSS manipulator.
LEGS = 6

# ----------------------------------------------------------------------------- Table I
L1_M = 0.082                      #: input-link length |O_iA_i|
L2_M = 0.285                      #: coupler length |A_iB_i|
BASE_RADIUS_M = 0.250             #: r_b, radius of the circle of the motor points O_i
PLATFORM_RADIUS_M = 0.145         #: r_p, radius of the circle of the platform points B_i
LAMBDA_B_DEG = (0.0, 100.0, 120.0, 220.0, 240.0, 340.0)        #: offset angles λ_b of the O_i
LAMBDA_P_DEG = (32.5, 67.5, 152.5, 187.5, 272.5, 307.5)        #: offset angles λ_p of the B_i
INPUT_LINK_MASS_KG = 0.184        #: m_l1
COUPLER_MASS_KG = 0.085           #: m_l2
PLATFORM_MASS_KG = 0.483          #: m_p

# ----------------------------------------------------------------- §3.4, the hybrid stepper
PHASE_RESISTANCE_OHM = 1.5        #: R of Eq. (21)
PHASE_INDUCTANCE_H = 6.5e-3       #: L of Eq. (21)
TORQUE_CONSTANT_NM_PER_A = 0.000455  #: K_m of Eqs. (21)-(23), as printed (SPEC: probably a unit misprint)
ROTOR_TEETH = 50                  #: N of Eq. (21)
ROTOR_INERTIA_KG_M2 = 17.65e-5    #: J_m of Eq. (22)
VISCOUS_FRICTION_NMS_PER_RAD = 0.178  #: K_v of Eq. (22)

# ----------------------------------------------------------------------------- §5, hardware
ENCODER_LINES = 4096              #: lines per revolution of each encoder
ENCODER_QUADRATURE = 4            #: 4x quadrature decoding
ENCODER_COUNTS_PER_REV = ENCODER_LINES * ENCODER_QUADRATURE

# ------------------------------------------------------------------ §5, the experiments
CASE_PAYLOAD_KG = {"I": 0.0, "II": 0.2}                          #: case I no load, case II 0.2 kg
CASE_FREQUENCY_RAD_S = {"I": math.pi / 10.0, "II": math.pi / 15.0}  #: ω of every reference sin(ωt)
TRANSLATION_AMPLITUDE_M = 0.03    #: x_d = y_d = 0.03 sin(ωt) m
ORIENTATION_AMPLITUDE_RAD = math.radians(5.0)  #: φ_d = θ_d = 5° sin(ωt) about x and y

# ------------------------------------------------------------------- §5, the controllers
LQR_GAIN = (80.0, 27.5e-3)        #: K = [K_θ, K_θ̇] [N·m/rad, N·m·s/rad]
SMC_LAMBDA_PER_S = 18.0           #: λ of Eq. (32)
SMC_ETA_NM = 0.1                  #: η of Eq. (33)
SMC_SWITCHING_GAIN_NM = 1.6       #: F of Eq. (35)

# --------------------------------------------------------------------- Tables II and III
#: The published metrics, as printed: translation max/min in m and MSE in m²; orientation max/min in degrees
#: and MSE in deg·rad (SPEC: every MSE is ≈ amplitude²/2 of its own max/min, so the orientation MSEs are
#: deg² × π/180).  Keys: (case, trajectory, controller).
TABLES: dict[tuple[str, str, str], dict[str, float]] = {
    ("I", "translation", "SMC"): dict(max_x_m=0.0016, max_y_m=0.0016, min_x_m=-0.0016, min_y_m=-0.0018,
                                      mse_x=1.29670e-06, mse_y=1.30870e-06),
    ("I", "translation", "LQR"): dict(max_x_m=0.002, max_y_m=0.002, min_x_m=-0.0021, min_y_m=-0.0022,
                                      mse_x=1.96060e-06, mse_y=1.99350e-06),
    ("I", "orientation", "SMC"): dict(max_phi_deg=0.2814, max_theta_deg=0.2939, min_phi_deg=-0.2747,
                                      min_theta_deg=-0.2601, mse_phi=6.5327e-04, mse_theta=6.4479e-04),
    ("I", "orientation", "LQR"): dict(max_phi_deg=0.3856, max_theta_deg=0.3914, min_phi_deg=-0.373,
                                      min_theta_deg=-0.3628, mse_phi=0.0013, mse_theta=0.0012),
    ("II", "translation", "SMC"): dict(max_x_m=6.7364e-04, max_y_m=6.6493e-04, min_x_m=-6.3295e-04,
                                       min_y_m=-6.5496e-04, mse_x=2.2321e-07, mse_y=2.1853e-07),
    ("II", "translation", "LQR"): dict(max_x_m=0.0017, max_y_m=0.0017, min_x_m=-0.0016, min_y_m=-0.0016,
                                       mse_x=1.2924e-06, mse_y=1.2789e-06),
    ("II", "orientation", "SMC"): dict(max_phi_deg=0.0513, max_theta_deg=0.0570, min_phi_deg=-0.0482,
                                       min_theta_deg=-0.0503, mse_phi=2.0966e-05, mse_theta=2.6284e-05),
    ("II", "orientation", "LQR"): dict(max_phi_deg=0.1889, max_theta_deg=0.2035, min_phi_deg=-0.1822,
                                       min_theta_deg=-0.1815, mse_phi=2.9709e-04, mse_theta=3.3151e-04),
}

# ------------------------------------------------------------------------- not published
#: The paper does not give its controllers' sample time.  1 ms (1 kHz, a usual rate for a Simulink real-time
#: target with a Quanser Q-PIDe board) is the one place this assumption is made.
ASSUMED_SAMPLE_TIME_S = 1e-3
