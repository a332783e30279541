"""Wire codecs and transports: SICK LMS 2xx telegrams, the hostlink, CAN (cantools + python-can)."""
