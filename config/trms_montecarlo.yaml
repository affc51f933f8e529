# Parameter distributions of `rotor_sim trms --runs N` (rotor_compose/simulation/montecarlo.py).
# The plant is drawn, the controller keeps its nominal model: a robustness study.
# Kinds: uniform_rel s (nominal x U(1-s, 1+s)), normal_rel s (nominal x (1 + N(0, s))),
# uniform [a, b], normal [mean, std]. Names are trms_node parameters.
model.k_fv: {uniform_rel: 0.03}    # main rotor thrust coefficient, +-3 %
model.k_fh: {uniform_rel: 0.03}    # tail rotor thrust coefficient, +-3 %
model.m_mr: {normal_rel: 0.01}     # main motor and rotor mass, 1 %
model.f_rv: {uniform_rel: 0.5}     # pitch friction (an assumption in config/trms.yaml)
model.f_rh: {uniform_rel: 0.5}     # yaw friction
