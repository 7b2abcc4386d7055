"""A plugin whose import fails, as when a third-party method needs a package that is not installed."""

raise ImportError("this plugin needs the package 'not_installed_cas'")
