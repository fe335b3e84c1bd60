"""Flight and campaign reports (`ftdb report`): data.py collects a plain snapshot of the
catalog, html.py renders it as one self-contained HTML file (figures from the dashboard's plot
code), pdf.py prints that file to PDF with headless Chromium."""
