# Coordinator (REFERENCE §3): who acts each tick. The teaching window (tau, early hand-back) and the
# sets S, L, A come from the teacher profile, so both sides share them.
stale_after_s: 0.03        # a student action stamped > 1.5 control periods before the tick is stale
hold_missing_ticks: 1      # one missing student action is bridged with its last value; two: teacher
P:                         # e'Pe in the status (REFERENCE §4, the reference implementation's P)
  - [140.6434, 0, 0, 0, 0, 0, 5.3276, 0, 0, 0]
  - [0, 134.7596, 0, 0, 0, 0, 0, 6.6219, 0, 0]
  - [0, 0, 134.7596, 0, 0, 0, 0, 0, 6.622, 0]
  - [0, 0, 0, 49.641, 0, 0, 0, 0, 0, 6.8662]
  - [0, 0, 0, 0, 11.1111, 0, 0, 0, 0, 0]
  - [0, 0, 0, 0, 0, 3.3058, 0, 0, 0, 0]
  - [5.3276, 0, 0, 0, 0, 0, 3.6008, 0, 0, 0]
  - [0, 6.6219, 0, 0, 0, 0, 0, 3.6394, 0, 0]
  - [0, 0, 6.622, 0, 0, 0, 0, 0, 3.6394, 0]
  - [0, 0, 0, 6.8662, 0, 0, 0, 0, 0, 4.3232]
