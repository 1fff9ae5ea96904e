"""The paper's abstraction of the environment (Sec. III-A, Def. III.1).

* :mod:`.environment_graph`: configuration spaces ``C_ij``, visibility graphs
  ``V_ij`` and the environment graph ``E``;
* :mod:`.visibility_search`: the all-pairs search engine behind ``E``;
* :mod:`.transition_system`: the transition system ``T``.
"""
