"""Baseline controllers: the laws a practitioner would pick instead of FTBCESO (issue 24).

Each is one module of the controller port (:mod:`ftc_pin.control.port`) and one registration:

==================  ========  ================================================================
module              name      law
==================  ========  ================================================================
pd_gravity          pdg       τ = G(q) − Kp e − Kd ė (Takegaki & Arimoto 1981)
computed_torque     ctc       τ = M(q)(q̈d − Kd ė − Kp e) + C q̇ + G (Spong et al., ch. 8)
ladrc               ladrc     linear ADRC per joint, discrete ESO (Gao 2003)
sliding_mode        smc       boundary-layer sliding mode (Slotine & Li 1991, ch. 7)
super_twisting      stsmc     super-twisting sliding mode (Levant 1993; Moreno & Osorio 2012)
nftsm               nftsm     nonsingular fast terminal sliding mode (Yang & Yang 2011)
ppc                 ppc       prescribed performance, low-complexity, no observer (Bechlioulis
                              & Rovithakis 2014): the funnel alone
==================  ========  ================================================================

Every builder derives its parameters from the arm by the one rule of
:mod:`ftc_pin.control.baselines.tuning_rule` (docs/baselines.md).
"""
