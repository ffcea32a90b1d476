"""What a user reads: every number computed once from a runs folder (:mod:`.results`, :func:`~.results.compute`),
the figures drawn from it (:mod:`.plots`, their panels :mod:`.charts`) and the report rendered from it (:mod:`.render`,
its tables :mod:`.tables`, written as Markdown and HTML by :mod:`.markup`); every file written through :mod:`.output`."""
