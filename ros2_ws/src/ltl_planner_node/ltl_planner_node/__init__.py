"""The LTL formula language (postfix/infix, progression, finite-trace semantics, decoding grammar)
and product-graph planning."""
