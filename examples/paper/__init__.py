"""The paper's reproduction pipeline behind ``examples/reproduce_paper.py`` (not library code).

``reproduce`` (plan, train and evaluate every row), ``table2`` (Table 2 with intervals),
``stats`` (paired bootstrap intervals), ``report`` (the tables and findings under results/).
"""
