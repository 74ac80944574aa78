"""The plant side of the cell: the PLC emulator, the pybullet arm and the scripted operator."""
