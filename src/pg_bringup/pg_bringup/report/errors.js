/*
 * Collects the page's script errors (uncaught exceptions, failed loads, rejected promises and
 * console.error calls) into the #errors element, so that they show on the page for the reader and in the
 * DOM for a headless browser's check. Runs first, in <head>, so that it sees the errors of the later
 * scripts; #errors does not exist yet then, hence the buffer.
 */
(function () {
  'use strict';
  const errors = [];
  function show() {
    const pre = document.getElementById('errors');
    if (pre && errors.length) {
      pre.textContent = errors.join('\n');
      pre.hidden = false;
    }
  }
  function add(message) {
    errors.push(String(message));
    show();
  }
  window.addEventListener('error', function (event) {
    if (event.message) {
      add(event.message + ' (' + (event.filename || 'inline') + ':' + (event.lineno || '?') + ')');
    } else {
      add('could not load ' + ((event.target && (event.target.src || event.target.tagName)) || 'a resource'));
    }
  }, true);
  window.addEventListener('unhandledrejection', function (event) {
    add('unhandled promise rejection: ' + event.reason);
  });
  const consoleError = console.error.bind(console);
  console.error = function () {
    add(Array.prototype.map.call(arguments, String).join(' '));
    consoleError.apply(null, arguments);
  };
  document.addEventListener('DOMContentLoaded', show);
})();
