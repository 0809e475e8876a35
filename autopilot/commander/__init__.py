"""The commander: flight modes, arming and failsafes as a pure state machine on vehicle time."""
