"""The FLLWR's hardware as the controller sees it: the sensors at their rates and precision, the IDUs'
torque envelope, and where the faults of :class:`~fllwr_gym.fllwr.params.faults.Faults` act on them."""
