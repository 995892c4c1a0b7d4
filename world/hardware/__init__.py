"""The hardware bridge: the real robot as the world's plant.

``packets`` is the units' wire format, ``config`` the robot file, ``units`` the TCP
links to the units, ``tracker`` the poses from a camera or an external tracker,
``plant`` the ``Plant`` they make together, ``bridge_process`` the ``bcsr bridge``
command, and ``emulator`` the rig (``bcsr emulate``) that stands in for the robot in
tests: the pymunk model behind emulated units and a synthetic camera.
"""
