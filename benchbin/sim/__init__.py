"""Engine-independent pieces of the heap POMDP: rho_0, camera sampling, noise, rendering, stop rule."""
