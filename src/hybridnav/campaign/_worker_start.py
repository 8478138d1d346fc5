"""Imported by the local engine's forkserver (its preload list): numba's per-process start-up done
once there, inherited by every worker it forks (:func:`hybridnav._numba_start.prepare_workers`)."""

from hybridnav._numba_start import prepare_workers

prepare_workers()
