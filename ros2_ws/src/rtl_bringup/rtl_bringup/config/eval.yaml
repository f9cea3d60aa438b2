# `rtl eval` (issue 8): Table I, Fig. 4 and Fig. 5 against the baselines. Schema and bounds of every
# key: rtl_bringup/evaluation.py (EvalConfig). Command-line flags override these values.
world: wild                 # world name or YAML path; learning and evaluation run on it
pushes: false               # the world's push schedule (the paper's experiments have none; --pushes turns it on)
methods: [rtl, teacher-only, drl, phy-drl, clf-drl]   # the order of the table and the plots
episodes: 6                 # learning episodes per method (the small default: 4-30 min on 2 cores, docs/results.md)
full_episodes: 4500         # --full: the paper's budget
checkpoints: 3              # checkpoints at ceil(episodes * k / checkpoints), k = 1..checkpoints (full: 1500/3000/4500)
learn_seed: 1000            # learning episode i runs on world seed learn_seed + i (the same for every method)
eval_seeds: [0, 1]          # held-out world seeds: each checkpoint is evaluated on each of them, frozen
max_time_s: 90.0            # episode time limit, sim s
jobs: 2                     # methods run in this many processes at once
agent_seed: 0               # network initialisation and exploration noise (the same for every method)
start_checkpoint: ""        # every learning method starts here; "" = the shipped student (models/student.pt)
teacher_profile: null       # HA-Teacher profile of rtl and teacher-only (null: the default profile)
out: results                # table1.md, table1.csv, the plots, logs/ and checkpoints/ go here
phy_drl:                    # Phy-DRL residual (REFERENCE §4): applied a = w_drl a_drl + w_model a_model
  w_drl: 0.35
  w_model: 0.65
clf:                        # CLF-DRL: r_clf = weight (V(e) - V(e1) - sigma T V(e)), V = e'Pe, T = control period
  sigma: 1.0                # 1/s, required decay rate of V
  weight: 100.0             # in place of the reward's lyapunov term (whose weight is also 100)
