"""The mission language's Lark grammar, shipped inside mtlc as the package mtlc.grammars."""
