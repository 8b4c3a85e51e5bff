# A second rule table for the fuzzy compensator (fuzzy.yaml's rule_table: signed), in
# which Δv may be negative when the robot is ahead of its reference. The composition
# layer (wmr_tracking.composition) puts this file's outputs and rules in place of
# fuzzy.yaml's; inputs, and_operator and the rest stay fuzzy.yaml's (or the scenario's).
#
# Table 1 has Δv >= 0 in every cell: a robot ahead of its reference (x_e < 0, i.e.
# |vartheta_e| > π/2) cannot slow down to let the reference catch up. Here the rows
# vartheta_e = PB and NB, the sets whose core [1.6, π] (resp. [-π, -1.6]) lies in
# |vartheta_e| > π/2, get the negated Δv of the vartheta_e = ZE row of their block
# (reference straight behind mirrors reference straight ahead): ZE, NS, NM, NB for
# de = ZE, PS, PM, PB. Their Δw and every other cell are Table 1's. Where PB or NB
# overlaps PM or NM (0.8 < |vartheta_e| < 1.6) the two rows blend, as in Table 1.
outputs:
  dv: {NB: -1.0, NM: -0.5, NS: -0.2, ZE: 0.0, PS: 0.2, PM: 0.5, PB: 1.0}
  dw: {NB: -2.0, NM: -1.0, NS: -0.5, ZE: 0.0, PS: 0.5, PM: 1.0, PB: 2.0}
rules:
  columns: [ZE, PS, PM, PB]
  P:
    PB: [ZE PB, NS PM, NM PS, NB ZE]
    PM: [ZE PB, ZE PM, ZE PS, PS ZE]
    PS: [ZE PM, PS PS, PS ZE, PM ZE]
    ZE: [ZE PM, PS ZE, PM ZE, PB ZE]
    NS: [ZE PM, PS NS, PS ZE, PM ZE]
    NM: [ZE PS, ZE NM, ZE NS, PS ZE]
    NB: [ZE PS, NS NM, NM NS, NB ZE]
  Z:
    PB: [ZE ZE, NS PM, NM PS, NB ZE]
    PM: [ZE ZE, PS PM, PS PS, PM ZE]
    PS: [ZE ZE, PS PS, PM ZE, PB ZE]
    ZE: [ZE ZE, PS ZE, PM ZE, PB ZE]
    NS: [ZE ZE, PS NS, PM ZE, PB ZE]
    NM: [ZE ZE, PS NM, PS NS, PM ZE]
    NB: [ZE ZE, NS NM, NM NS, NB ZE]
  N:
    PB: [ZE NS, NS PM, NM PS, NB ZE]
    PM: [ZE NS, ZE PM, ZE PS, PS ZE]
    PS: [ZE NM, PS PS, PS ZE, PM ZE]
    ZE: [ZE NM, PS ZE, PM ZE, PB ZE]
    NS: [ZE NM, PS NS, PS ZE, PM ZE]
    NM: [ZE NB, ZE NM, ZE NS, PS ZE]
    NB: [ZE NB, NS NM, NM NS, NB ZE]
