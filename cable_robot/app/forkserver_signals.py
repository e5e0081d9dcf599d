"""Imported by multiprocessing's fork server, the parent of the local Dask workers, as it
starts (:func:`cable_robot.app.cluster.start_forkserver` puts it on the server's preload
list): SIGINT ignored, then unblocked.

The server reads its SIGINT handler after the preloads and gives it to every process it
forks, so the workers (and a nanny's restart of a dead one) ignore a Ctrl-C in the
terminal; it reaches the driver alone, which cancels the work and closes the cluster.
The driver starts the server with SIGINT blocked, so that a Ctrl-C before this import
cannot kill the server, and is never lost in the driver (it stays pending there and is
handled once the start is over).
"""

import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
