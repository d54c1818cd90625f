% Aarsnes & Shor's MAIN.m (Well B, 60 s) without its figures, writing the trace as a CSV.
%   octave-cli scripts/peer/run_wellb.m PEER_REPO OUT.csv
% PEER_REPO: a checkout of github.com/Open-Source-Drilling-Community/Aarsnes-and-Shor-Torsional-Model
% (MIT); its parameters_WellB.m and torsionalWaveStep.m run unchanged. This loop is MAIN.m's: the
% set-point lagged 1 s to 40 rpm, the PI 38e3 e + 100e3 int e every 10 ms, from rest, bit off bottom.
% Columns: the bit (the last collar cell), the top drive, the motor torque and the string torque at
% the top (the first pipe cell). docs/well.md compares it with the twin (pipeline/well_study --peer).
args = argv();
addpath(args{1});
mu = .3; fRat = 0.65; oThres = 1.5; MD = 2500;
p = parameters_WellB(MD, mu, fRat, oThres);
omega_stat = 40/60*2*pi;
p.dt = .01; t = 0:p.dt:60; Nt = numel(t);
Pt = p.Pp + p.Pc;
x = zeros(2*Pt+1, Nt+1);
y = zeros(1, Nt); ts = zeros(1, Nt);
omega_sp = 0; II = 0;
for k = 1:Nt
  omega_sp = omega_sp + (omega_stat - omega_sp)/(1/p.dt);
  Otd = x(2*Pt+1, k);
  u.tau_Motor = (omega_sp - Otd)*38e3 + II*100e3;
  II = II + p.dt*(omega_sp - Otd);
  u.wb = 0;
  x(:, k+1) = torsionalWaveStep(p, x(:, k), u);
  y(k) = u.tau_Motor;
  ts(k) = x(1, k+1)*p.Jp*p.Gp;   % string torque at the top (first pipe cell)
end
ob = x(2*Pt, 2:end);   % the last collar cell: the bit
otd = x(2*Pt+1, 2:end);
M = [t(:)+p.dt, ob(:), otd(:), y(:), ts(:)];
fid = fopen(args{2}, 'w');
fprintf(fid, 't [s],omega [rad/s],theta_dot [rad/s],motor_torque [N m],surface_torque [N m]\n');
fprintf(fid, '%.4f,%.6f,%.6f,%.3f,%.3f\n', M');
fclose(fid);
printf('Pp %d Pc %d Jc %.4e Ac %.4e Cro %.6f\n', p.Pp, p.Pc, p.Jc, p.Ac, p.Cro);
