"""Turn-based pursuit-evasion games with uncertain bearings (thesis chapters 10 and 11).

* ``theory``     closed forms: Corollary 1 rate, T_alpha, rho, eta; Theorems 11.1 and 11.3
* ``game``       the turn engine (measure, pursuer moves, capture check, evader moves)
* ``pursuers``   deterministic open-plane pursuers (bearing, smoothed, drift-corrected)
* ``open_plane`` Algorithm 10.1's evader (rounds that grow the separation)
* ``covering``   the covered region Omega(p) and the pursuer of 11.1.2
* ``lion_man``   the three-phase evader of 11.1.1, simple evaders, ``play_lion_man``
"""
