"""The Modbus/TCP gateway: the emulated Advantech APAX controller's tag memory and network face."""
