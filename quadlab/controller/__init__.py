"""The control automaton ``C`` (Def. III.4).

* :mod:`.control_automaton`: the immutable machine, its :class:`Run`, and exhaustive verification;
* :mod:`.exports`: ``C`` as a Matlab/Octave function, a Python module and JSON.
"""
