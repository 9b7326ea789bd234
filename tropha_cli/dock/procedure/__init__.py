"""The docking procedure as a pure state machine: ``machine.step(state, observation)`` gives the
next state and command; perception turns images into observations; nothing here touches a device,
a file or a clock."""
