# Well B of Aarsnes & Shor (2018, JPSE 163: 712-721), the off-bottom start-up of their open model
# (GitHub Open-Source-Drilling-Community/Aarsnes-and-Shor-Torsional-Model, parameters_WellB and MAIN),
# modelled physically: `drill-twin simulate config/well_b.yaml --duration 60` (docs/well.md).
# The well: mapping (model/well.py) is the string; L1, L2 and the radii below only describe it
# for the keys the paper's string needs (the bit-rock keys are unused off bottom).

# Model and numerics
model: M2               # M1 (2-DOF: spring C + inertia I) | M2 (torsional wave equation, pipe + BHA)
alpha: 1.0              # M2 wave-speed parameter in (0, 1]; the bit carries I2 = (1 - alpha) I [-]
N1: 64                  # M2 torsional finite elements over pipe + BHA [-]
N2: 64                  # nodes of the depth-of-cut grid over one blade sector 2 pi / nb [-]
cutting_scheme: characteristic  # characteristic (exact transport, no CFL limit) | upwind (first order, sub-cycled)
M1_stiffness: printed   # printed: C below (Table 1) | series: pipe + BHA in series, the alpha -> 0 limit of M2
dt: 2.0e-4              # largest physics step [s]; the simulator also keeps below the wave stability limit
torsion_scheme: well  # M2 torsion: characteristics (exact delay lines, wave_dt) | elements (N1 lumped elements, dt)
wave_dt: 8.0e-4         # M2 characteristics: largest wave step dt = dx / c [s]; dx = 200 m / 64 = 3.125 m at alpha = 1
bit_substeps: 1         # M2 characteristics: implicit bit steps per wave step [-]

# Structure (Table 1)
L1: 2270.0              # drill-pipe length [m]
L2: 230.0               # BHA length [m]
r_po: 0.0732645           # drill-pipe outer radius [m]
r_pi: 0.061512           # drill-pipe inner radius [m]
r_co: 0.097129           # collar (BHA) outer radius [m]
r_ci: 0.046430           # collar (BHA) inner radius [m]
rho: 7850.0             # density [kg/m^3]
G: 61.0e+9               # shear modulus [Pa]
M: 24614.40             # lumped axial mass (the BHA) [kg]
I: 112.67               # M1 lumped inertia [kg m^2]; M2 puts (1 - alpha) I at the bit
C: 469.05               # M1 torsional spring as printed [N m/rad] (see M1_stiffness)

# Bit and rock (Table 1; nb from NOTES.md)
nb: 4                   # number of blades [-]
a: 0.108                # bit radius [m]
l: 0.0012               # wearflat length [m]
eps1: 0.252e+9           # rock intrinsic specific energy [Pa]
eps2: 0.504e+9           # listed in Table 1, used by no equation of the paper [Pa]
sigma1: 0.252e+9         # contact strength, forward rotation [Pa]
sigma2: 0.504e+9         # contact strength, backward rotation [Pa]
zeta: 0.38              # cutter inclination coefficient [-]
mu: 0.80                # friction coefficient [-]
gamma: 1.00             # bit geometry parameter [-]
c1: 1.0e-5              # regularisation of the wearflat contact in axial speed [m/s]
c2: 1.0e-1              # regularisation of friction and contact strength in bit speed [rad/s]
c3: 1.0e-3              # regularisation of the cutting energy in bit speed [rad/s]

# Operation
Omega0: 4.18879          # 40 rpm [rad/s]; the well's drive (below) sets the speed
W0: 172.0e+3             # weight on bit (submerged weight - hook load) [N]; d0 = 1.00 mm
dOmega0: 0.1            # initial speed excess of (18), (19) as a fraction of Omega0 [-]
top_drive_speed_max: 60.0  # commands beyond +-60 rad/s (573 rpm) are refused [rad/s]
W0_max: 1.0e+6          # weight-on-bit commands above this are refused [N]
top_drive: inertia       # ideal: the speed is imposed (the paper) | inertia: J_TD driven by a motor torque
J_TD: 2900.0            # top-drive inertia [kg m^2] (Aarsnes & Shor 2018; NORCE's default)
tau_min: -60.0e+3       # motor torque lower limit [N m]; many real drives cannot brake: 0
tau_max: 60.0e+3        # motor torque upper limit [N m]; top_drive_speed_max is the drive's speed limit

# Regimes and metrics
omega_stick: 0.5        # the bit is stuck while |omega| <= omega_stick; backward below -omega_stick [rad/s]
bounce_W: 0.01          # bit bounce (off bottom) while W < bounce_W * W0 [-]
settle_time: 30.0       # metrics use t > settle_time (or the second half of shorter runs) [s]
severity_window: 20.0   # sliding window of the stick-slip severity [s]

# The well (model/well.py): survey, sections from the bit up, mud, side friction, bit, start, drive
well:
  md: 2500.0                      # measured depth of the bit [m]
  survey: [[0.0, 0.0], [500.0, 0.0], [1600.0, 60.0], [2500.0, 60.0]]  # md [m], inclination [deg]
  sections:
    # their four collars (48.7/114.8/56.7/38.88 m) averaged by length as their code does, without
    # its extra pi on J: area, polar moment, contact radius of the equivalent 230 m section
    - {name: BHA, length: 230.0, area: 2.286619e-2, J: 1.498193e-4, r_contact: 0.097129,
       G: 67.0e+9, rho: 7850.0}
    - {name: drill pipe, length: 2270.0, OD: 0.146529, ID: 0.123024, G: 61.0e+9, rho: 7850.0}
  mud_density: 0.0                # no buoyancy (as their Well B)
  c_v: 0.0833                     # viscous damping omega' = -c_v omega [1/s] (their kt at their grid)
  mu_s: 0.3                       # side friction coefficient [-]
  ratio: 0.65                     # dynamic / static friction [-]
  omega_th: 1.5                   # static while |omega| < omega_th [rad/s]
  bit: off_bottom
  start: rest
  # PI on the top-drive speed every 10 ms, the set-point lagged (1 s) from 0 to 40 rpm
  drive: {Kp: 38.0e+3, Ki: 100.0e+3, period: 0.01, setpoint: 4.1887902, lag: 1.0}
