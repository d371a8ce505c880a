"""
The closed loop, in one home.

``plant`` holds what every loop shares (RK4 integration, saturation and hold,
divergence), ``results`` what a loop gives back; ``single`` runs one closed
loop, ``batch`` many at once, ``compiled`` either of them in numba.  The ROS
plant node steps the same ``plant.PlantIntegrator``.
"""
