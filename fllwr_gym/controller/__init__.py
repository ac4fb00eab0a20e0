"""The landing controller of 000 Sec. 4, one module per part.

``phases`` (state switching, Sec. 4.2), ``trajectory`` (Sec. 4.3, Eq. 21-22), ``compliance`` (Sec. 4.4,
Eq. 23-24), ``force_distribution`` (the stabilizer's Eq. 29-31). The composing ``LandingController`` and
the PID/impedance loop are still to come (issue 3).
"""
