"""``bagnold-analysis report``: a campaign's numbers, their markdown and the files.

``numbers`` (everything ``numbers.json`` holds), ``campaign`` and ``campaign_numbers`` (its
campaign part: realisations, finite size over every table, compared campaigns, facts),
``cells`` (the cells of the report's tables), ``markdown`` and ``campaign_markdown`` (REPORT.md's
block and the README's Results, functions of the numbers record alone) and ``writer``
(``write_report``: the one module that writes the report's files).
"""
