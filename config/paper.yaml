# The paper's parameter set (Table 1) plus the values it does not give (shared/paper/NOTES.md).
# SI units throughout. Keys are the paper's symbols; override any of them with --set KEY=VALUE.

# Model and numerics
model: M2               # M1 (2-DOF: spring C + inertia I) | M2 (torsional wave equation, pipe + BHA)
alpha: 1.0              # M2 wave-speed parameter in (0, 1]; the bit carries I2 = (1 - alpha) I [-]
N1: 64                  # M2 torsional finite elements over pipe + BHA [-]
N2: 64                  # nodes of the depth-of-cut grid over one blade sector 2 pi / nb [-]
cutting_scheme: characteristic  # characteristic (exact transport, no CFL limit) | upwind (first order, sub-cycled)
M1_stiffness: printed   # printed: C below (Table 1) | series: pipe + BHA in series, the alpha -> 0 limit of M2
dt: 2.0e-4              # largest physics step [s]; the simulator also keeps below the wave stability limit
torsion_scheme: characteristics  # M2 torsion: characteristics (exact delay lines, wave_dt) | elements (N1 lumped elements, dt)
wave_dt: 1.0e-3         # M2 characteristics: largest wave step dt = dx / c [s]; dx = 200 m / 64 = 3.125 m at alpha = 1
bit_substeps: 1         # M2 characteristics: implicit bit steps per wave step [-]

# Structure (Table 1)
L1: 1000.0              # drill-pipe length [m]
L2: 200.0               # BHA length [m]
r_po: 0.0635            # drill-pipe outer radius [m]
r_pi: 0.0540            # drill-pipe inner radius [m]
r_co: 0.0762            # collar (BHA) outer radius [m]
r_ci: 0.0280            # collar (BHA) inner radius [m]
rho: 7800.0             # density [kg/m^3]
G: 77.0e+9               # shear modulus [Pa]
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
Omega0: 14.42           # imposed top-drive speed [rad/s] (137.7 rpm)
W0: 172.0e+3             # weight on bit (submerged weight - hook load) [N]; d0 = 1.00 mm
dOmega0: 0.1            # initial speed excess of (18), (19) as a fraction of Omega0 [-]
top_drive_speed_max: 60.0  # commands beyond +-60 rad/s (573 rpm) are refused [rad/s]
W0_max: 1.0e+6          # weight-on-bit commands above this are refused [N]
top_drive: ideal        # ideal: the speed is imposed (the paper) | inertia: J_TD driven by a motor torque
J_TD: 2900.0            # top-drive inertia [kg m^2] (Aarsnes & Shor 2018; NORCE's default)
tau_min: -60.0e+3       # motor torque lower limit [N m]; many real drives cannot brake: 0
tau_max: 60.0e+3        # motor torque upper limit [N m]; top_drive_speed_max is the drive's speed limit

# Regimes and metrics
omega_stick: 0.5        # the bit is stuck while |omega| <= omega_stick; backward below -omega_stick [rad/s]
bounce_W: 0.01          # bit bounce (off bottom) while W < bounce_W * W0 [-]
settle_time: 50.0       # metrics use t > settle_time (or the second half of shorter runs) [s]
severity_window: 20.0   # sliding window of the stick-slip severity [s]
