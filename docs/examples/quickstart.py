"""Quick start in Python: a design, thresholds for 1 % false alarms per flight, and the detection and isolation
rates of the paper's faulty scenario with their 95 % intervals -- the defaults of the command line.

    python docs/examples/quickstart.py          # about a minute on two cores; writes ./design once
"""

from lpvjax.evaluate import api


def main(folder="design", n_tune=1000, n_fly=200):
    design = api.design(folder)  # the default design, synthesized once into folder
    # tuned on the fault-free flights of the scenario flown, then validated on n_tune fresh ones
    thresholds = api.tune(design, far=0.01, n=n_tune, scenario="paper-faulty")
    flights = api.simulate(design, "paper-faulty", n=n_fly, thresholds=thresholds)
    return api.rates(flights, design)  # one row per fault: rates with _lo / _hi bounds


if __name__ == "__main__":
    print(main().to_string(index=False))
