"""A synthetic twin of a person: an operator profile fitted to the person's trials.

``pegexp fit-operator DIR`` reads a person's trials (the operator station's, or any
results folder whose condition has an operator), simulates the synthetic operator
on the same trials at candidate profiles, and picks the profile whose trials match
the person's by the simulated method of moments:

- :mod:`pegexp.twin.statistics`: what is compared (per trial, and the moments);
- :mod:`pegexp.twin.fields`: which profile fields can be fitted, and their ranges;
- :mod:`pegexp.twin.recording`: the person's trials as read from the folder;
- :mod:`pegexp.twin.simulate`: the twin's trials, as jobs of the job runner;
- :mod:`pegexp.twin.estimate`: emulator, objective, bootstrap, identification;
- :mod:`pegexp.twin.fit`: one person, or a population, end to end;
- :mod:`pegexp.twin.write`: the profile table, fit.md, fit.csv and the figure.
"""
