"""The runs behind the reports: task running, the claims, the sweep, the sensitivity study, the agents study.

Below ``report/`` (which only renders what these return) and above ``campaign/`` (whose
process pool runs the tasks); the command line calls a runner here, then a renderer.
"""
