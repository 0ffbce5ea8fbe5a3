"""Several robots localizing one stationary tag together (thesis chapters 6 and 7).

* ``offline``: the optimal offline measurement plans for a known target: one robot
  (Algorithm 6.1), two robots (Algorithm 6.2), n = 2k robots (Theorem 6.1) and two
  robots under a communication radius (Algorithm 6.3).
* ``multistep``: MULTI-STEP (Algorithm 7.1), the online conversion, in the thesis'
  abstract setting (Gaussian bearings, batch estimator) for the study of section 7.2.1.
* ``sync``: the measurement exchange between robots over lossy radio links (what a robot
  knows is what it has received), used by the world controller
  ``twin.missions.multistep``.
"""
