"""Bounded YAML: every YAML text the project reads from a user passes here first.

A YAML text can describe far more data than it holds: an alias (``*a``) repeats the node of
its anchor (``&a``) without copying it, so ten lines of nested aliases (the "billion laughs"
document) describe 10^9 list items. Python shares the aliased objects, so loading costs
nothing, but anything that walks the result (``repr`` in an error message, a deep copy,
``OmegaConf.create``) takes memory and time without bound. :func:`load_yaml` and
:func:`check_yaml` refuse, with a :class:`~gearsim.ParameterError`:

* a text over ``max_bytes`` (default :data:`MAX_YAML_BYTES`);
* a document of more than ``max_nodes`` nodes once every alias is expanded (default
  :data:`MAX_YAML_NODES`), counted on the composed node graph, in time proportional to the
  text, without expanding anything; a recursive alias (``&a [*a]``), which expands without end;
* nesting deeper than :data:`MAX_YAML_DEPTH`;
* a mapping that names a key twice (YAML keeps the last silently), with ``unique_keys``.

Messages quote at most a short excerpt of the text or the value.
"""

from __future__ import annotations

from pathlib import Path

from ._validation import ParameterError, excerpt

__all__ = ["MAX_YAML_BYTES", "MAX_YAML_NODES", "MAX_YAML_DEPTH", "load_yaml", "check_yaml",
           "read_yaml_file"]

#: the largest YAML text read (bytes): a fault file or a stored config is a few kB
MAX_YAML_BYTES = 1 << 20
#: the most nodes (scalars, lists, mappings) of a document with its aliases expanded; a
#: training config holds a few hundred
MAX_YAML_NODES = 100_000
#: the deepest nesting of lists and mappings
MAX_YAML_DEPTH = 64


def _loader_class(unique_keys: bool, what: str):
    import yaml

    class Loader(yaml.SafeLoader):
        """SafeLoader; with ``unique_keys`` a mapping naming a key twice is refused."""

    if unique_keys:
        def mapping(loader, node, deep=False):
            # YAML merge keys (<<: *base) are not keys of their own: the explicit keys count
            keys = [loader.construct_object(k, deep=deep) for k, _ in node.value
                    if k.tag != "tag:yaml.org,2002:merge"]
            try:
                twice = sorted({str(k) for k in keys if keys.count(k) > 1})
            except TypeError:  # an unhashable key is refused by construct_mapping below
                twice = []
            if twice:
                raise ParameterError(f"{what} names {', '.join(twice)[:120]} twice in one "
                                     f"mapping (line {node.start_mark.line + 1})")
            return loader.construct_mapping(node, deep=deep)

        Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    return Loader


def _expanded_size(root, what: str, max_nodes: int) -> int:
    """Nodes of the document with every alias expanded, counted once per distinct node (the
    composer returns an alias as its anchor's node object), iteratively (no recursion)."""
    import yaml

    size, state = {}, {}  # id -> expanded size; id -> 1 (being counted), 2 (done)
    stack = [(root, 0, False)]
    while stack:
        node, depth, children_done = stack.pop()
        key = id(node)
        if children_done:
            if isinstance(node, yaml.MappingNode):
                kids = [n for pair in node.value for n in pair]
            else:
                kids = node.value
            total = 1 + sum(size[id(k)] for k in kids)
            size[key], state[key] = total, 2
            if total > max_nodes:
                raise ParameterError(f"{what} expands to more than {max_nodes} YAML nodes "
                                     "(aliases repeat their anchor's data): refused as too "
                                     "large")
            continue
        if state.get(key) == 2:
            continue
        if state.get(key) == 1:
            raise ParameterError(f"{what}: a YAML alias refers to a node that contains it "
                                 f"(line {node.start_mark.line + 1}): a recursive document")
        if depth > MAX_YAML_DEPTH:
            raise ParameterError(f"{what} nests lists and mappings more than {MAX_YAML_DEPTH} "
                                 f"deep (line {node.start_mark.line + 1})")
        if isinstance(node, yaml.ScalarNode):
            size[key], state[key] = 1, 2
            continue
        state[key] = 1
        stack.append((node, depth, True))
        kids = ([n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
                else node.value)
        for k in kids:
            if state.get(id(k)) == 1:
                raise ParameterError(f"{what}: a YAML alias refers to a node that contains it "
                                     f"(line {k.start_mark.line + 1}): a recursive document")
            if state.get(id(k)) != 2:
                stack.append((k, depth + 1, False))
    return size[id(root)]


def _reason(exc) -> str:
    """A YAML error in one short line: the problem and where it is."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or str(exc)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return excerpt(" ".join(str(problem).split()), 200).strip("'\"") + where


def _compose(text, what, unique_keys, max_bytes, max_nodes, invalid_ok=False):
    import yaml

    if isinstance(text, bytes):
        if len(text) > max_bytes:
            raise ParameterError(f"{what} is {len(text)} bytes of YAML, more than the "
                                 f"{max_bytes} read")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise ParameterError(f"{what} is not a UTF-8 text (YAML) file") from None
    if not isinstance(text, str):
        raise ParameterError(f"{what} must be YAML text, got {type(text).__name__}")
    if len(text.encode("utf-8", "surrogatepass")) > max_bytes:
        raise ParameterError(f"{what} is more than {max_bytes} bytes of YAML, more than is "
                             "read")
    loader = _loader_class(unique_keys, what)(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as exc:
            if invalid_ok:
                return loader, None, False
            raise ParameterError(f"{what} is not valid YAML: {_reason(exc)}") from None
        except RecursionError:
            raise ParameterError(f"{what} nests lists and mappings too deep") from None
        if node is not None:
            _expanded_size(node, what, max_nodes)
        return loader, node, True
    except BaseException:
        loader.dispose()
        raise


def check_yaml(text, *, what: str = "YAML text", max_bytes: int = MAX_YAML_BYTES,
               max_nodes: int = MAX_YAML_NODES, invalid_ok: bool = False) -> bool:
    """Refuse ``text`` (str or bytes) unless it is one YAML document within the bounds (see
    the module); nothing is constructed. For text that another parser (``OmegaConf.create``)
    then reads. With ``invalid_ok``, text that is not YAML returns False instead (True for
    YAML within the bounds)."""
    loader, _, valid = _compose(text, what, False, max_bytes, max_nodes, invalid_ok)
    loader.dispose()
    return valid


def load_yaml(text, *, what: str = "YAML text", unique_keys: bool = True,
              max_bytes: int = MAX_YAML_BYTES, max_nodes: int = MAX_YAML_NODES):
    """The data of one YAML document (safe types only), within the bounds of the module;
    :class:`~gearsim.ParameterError` naming ``what`` otherwise."""
    import yaml

    loader, node, _ = _compose(text, what, unique_keys, max_bytes, max_nodes)
    try:
        return None if node is None else loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ParameterError(f"{what} is not valid YAML: {_reason(exc)}") from None
    except TypeError as exc:  # e.g. a list as a mapping key (unhashable)
        raise ParameterError(f"{what}: {excerpt(str(exc), 200)} (a list or mapping used as a "
                             "key?)") from None
    finally:
        loader.dispose()


def read_yaml_file(path, *, what: str | None = None, unique_keys: bool = True,
                   max_bytes: int = MAX_YAML_BYTES, max_nodes: int = MAX_YAML_NODES):
    """:func:`load_yaml` of the file at ``path``, reading at most ``max_bytes`` + 1 bytes (a
    larger file, or a device that never ends, is refused without reading it all)."""
    what = what or str(path)
    try:
        with open(Path(path), "rb") as fh:
            data = fh.read(max_bytes + 1)
    except IsADirectoryError:
        raise ParameterError(f"{what} is a folder, not a YAML file") from None
    except OSError as exc:
        raise ParameterError(f"{what}: cannot read it ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise ParameterError(f"{what} is larger than {max_bytes} bytes: not read as YAML")
    return load_yaml(data, what=what, unique_keys=unique_keys, max_bytes=max_bytes,
                     max_nodes=max_nodes)
