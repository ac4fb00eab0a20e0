"""The landing controller of 000 Sec. 4, one module per part.

``phases`` (state switching, Sec. 4.2), ``trajectory`` (Sec. 4.3, Eq. 21-22), ``compliance`` (Sec. 4.4,
Eq. 23-24), ``stabilizer`` (PID of Eq. 27-28, the demand of Eq. 29, joint impedance Eq. 18) and
``force_distribution`` (Eq. 29-31). The composing ``LandingController`` that runs them on the robot's
sensors is still to come (issue 3).
"""
