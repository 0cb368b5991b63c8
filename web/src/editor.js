// The scene editor: CodeMirror 6 with TOML (or JSON) highlighting, and each error shown in a
// box under the line it belongs to.

import { basicSetup } from "codemirror";
import { EditorView, Decoration, WidgetType } from "@codemirror/view";
import { StateEffect, StateField, Compartment } from "@codemirror/state";
import { StreamLanguage } from "@codemirror/language";
import { toml } from "@codemirror/legacy-modes/mode/toml";
import { json } from "@codemirror/lang-json";
import { oneDark } from "@codemirror/theme-one-dark";

class ErrorWidget extends WidgetType {
  constructor(error) {
    super();
    this.error = error;
  }
  eq(other) {
    return other.error.text === this.error.text;
  }
  toDOM() {
    const div = document.createElement("div");
    div.className = "cm-softex-error";
    const col = Math.max(this.error.column, 1);
    // The caret under the column, then the message.
    div.textContent = `${" ".repeat(col - 1)}^ ${this.error.message}`;
    return div;
  }
}

const setErrors = StateEffect.define();

const errorField = StateField.define({
  create: () => Decoration.none,
  update(deco, tr) {
    deco = deco.map(tr.changes);
    for (const e of tr.effects) {
      if (e.is(setErrors)) {
        const doc = tr.state.doc;
        const widgets = e.value
          .filter((err) => err.line >= 1 && err.line <= doc.lines)
          .map((err) =>
            Decoration.widget({ widget: new ErrorWidget(err), block: true, side: 1 }).range(doc.line(err.line).to),
          );
        deco = Decoration.set(widgets, true);
      }
    }
    return deco;
  },
  provide: (f) => EditorView.decorations.from(f),
});

const theme = EditorView.theme({
  "&": { height: "100%", fontSize: "13px" },
  ".cm-scroller": { fontFamily: "ui-monospace, SFMono-Regular, Menlo, Consolas, monospace" },
  ".cm-softex-error": {
    whiteSpace: "pre",
    fontFamily: "ui-monospace, SFMono-Regular, Menlo, Consolas, monospace",
    color: "#ffb4a8",
    background: "#4a1f1a",
    padding: "1px 4px",
  },
});

/// An editor in `parent`; `onChange(text, transaction)` after each edit.
export function createEditor(parent, onChange) {
  const language = new Compartment();
  const view = new EditorView({
    parent,
    extensions: [
      basicSetup,
      oneDark,
      EditorView.lineWrapping,
      language.of(StreamLanguage.define(toml)),
      errorField,
      theme,
      EditorView.updateListener.of((u) => {
        if (u.docChanged) onChange(u.state.doc.toString(), u.transactions);
      }),
    ],
  });
  return {
    view,
    getText: () => view.state.doc.toString(),
    /// Replace the whole text (an example, or setSceneText); `json` picks the highlighting.
    setText(text, isJson = false) {
      view.dispatch({
        changes: { from: 0, to: view.state.doc.length, insert: text },
        effects: [language.reconfigure(isJson ? json() : StreamLanguage.define(toml)), setErrors.of([])],
      });
    },
    /// Replace `from..to` (UTF-16 offsets), e.g. a key's position while it is dragged.
    replace(from, to, insert, userEvent = "input.drag") {
      view.dispatch({ changes: { from, to, insert }, userEvent });
    },
    showErrors(errors) {
      view.dispatch({ effects: setErrors.of(errors) });
    },
  };
}
