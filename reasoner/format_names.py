"""The names of afford sparql's answer formats, in a module that imports nothing: the command line's parser needs
them before rdflib is loaded (reasoner.result_formats writes the formats)."""

#: Formats of rows and of yes-no answers; ``table`` is for people, the others are the W3C's.
ROW_FORMATS = ("table", "json", "xml", "csv", "tsv")
#: Formats of graphs (construct, describe).
GRAPH_FORMATS = ("turtle", "ntriples")
FORMATS = ROW_FORMATS + GRAPH_FORMATS
