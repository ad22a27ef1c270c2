"""Suite-wide set-up.

A shell without job control starts a background command with SIGINT ignored, and an ignored
signal stays ignored across exec: the interrupt tests' children (``probskin sample``,
``probskin batch``) would then not even get Python's KeyboardInterrupt handler, and Ctrl-C
tests would see them finish normally (a CI run started in the background did). A handled
signal is reset to its default on exec, so installing Python's handler here gives every
child the disposition a terminal would.
"""

import signal

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
